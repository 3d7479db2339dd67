"""Execute notebooks/07_real_physics.ipynb end to end (no skipping)."""

from __future__ import annotations

from _notebooks import execute_notebook


def test_notebook_07_runs_clean():
    text = execute_notebook("07_real_physics.ipynb")
    # The paper-model loop loses the bound on the rigid body, the exact-model loop holds it;
    # the no-PPB run with two outages tumbles with the status ok; rank 2 is uncontrollable.
    assert "model=paper      outcome=bound_lost" in text
    assert "model=rigid-body outcome=held" in text
    assert "status: ['ok'] | outcome: ['tumbling']" in text
    assert "as-printed sigma_min(J Lambda_eff)" in text and "controllable = False" in text
