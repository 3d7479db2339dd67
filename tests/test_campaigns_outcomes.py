"""Outcome classes and controllability in campaigns: the run table's ``outcome``,
``sigma_min`` and ``controllable`` columns, P(held | controllable), old folders refused,
the misalignment and integer dispersions and per-variant parameters."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.plant import DEFAULT_THRUSTER_MATRIX
from ftcblocks.campaigns import (
    Campaign,
    Dispersions,
    Grid,
    Integers,
    Misalignment,
    Variant,
    held_probability,
    parse_key,
    read_runs,
    run_campaign,
)
from ftcblocks.campaigns.config import campaign_from_dict
from ftcblocks.campaigns.dispersions import rotation_matrix, run_stream
from ftcblocks.campaigns.figures import failure_map_figure
from ftcblocks.campaigns.report import markdown_report, summarize, write_report
from ftcblocks.campaigns.stats import failure_map, outcome_counts, wilson_interval
from ftcblocks.outcomes import OUTCOMES

T_FINAL = 0.3


def _campaign(**kw):
    grid = Grid(
        {
            "lambda23": (
                (parse_key("fault.effectiveness[1]"), parse_key("fault.effectiveness[2]")),
                np.array([0.0, 1.0]),
            )
        }  # fmt: skip
    )
    base = dict(
        variants=(
            Variant("ppb", {"controller": "ppb"}),
            Variant("bs", {"controller": "backstepping"}),
        ),
        dispersions=Dispersions(
            {"fault.onset": (parse_key("fault.onset"), Integers(0, 1))}, grid=grid, seed=4
        ),
        runs=4,
        t_final=T_FINAL,
        chunk_size=2,
        output_step=0.01,
    )
    base.update(kw)
    return Campaign(**base)


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    out = tmp_path_factory.mktemp("outcomes")
    camp = _campaign()
    return camp, run_campaign(camp, out, progress=False), out


def test_columns_and_their_types(done):
    _, table, _ = done
    assert {"outcome", "sigma_min", "controllable"} <= set(table.columns)
    assert set(table["outcome"]) <= set(OUTCOMES)
    assert table["controllable"].dtype == bool
    # outcome held <=> the bound held (phi0 < pi: inside the band is never a tumble).
    assert ((table["outcome"] == "held") == table["bound_held"]).all()


def test_sigma_min_against_numpy_svd(done):
    _, table, _ = done
    for _, row in table.iterrows():
        # The paper scenario's faults on thrusters 0 and 3 (from t = 0), the grid on 1 and 2.
        lam = np.array([0.5, row["fault.effectiveness[1]"], row["fault.effectiveness[2]"], 0.7])
        want = np.linalg.svd(DEFAULT_THRUSTER_MATRIX * lam, compute_uv=False)[-1]
        assert_allclose(row["sigma_min"], want, atol=1e-12)
        assert row["controllable"] == (row["fault.effectiveness[1]"] > 0)


def test_uncontrollable_cells_and_conditional_probability(done):
    _, table, _ = done
    held = held_probability(table)
    for _, row in held.iterrows():
        sub = table[table["variant"] == row["variant"]]
        ctrl = sub[sub["controllable"]]
        assert row["n_controllable"] == len(ctrl) == 2
        k = int((ctrl["outcome"] == "held").sum())
        assert row["held_controllable"] == k
        lo, hi = wilson_interval(k, len(ctrl))
        assert_allclose([row["p_held_controllable_lo"], row["p_held_controllable_hi"]], [lo, hi])
        assert_allclose(row["p_held"], (sub["outcome"] == "held").mean())
    counts = outcome_counts(table)
    assert list(counts.columns) == ["variant", *OUTCOMES]
    assert counts[list(OUTCOMES)].to_numpy().sum() == len(table)


def test_held_probability_on_a_constructed_table():
    table = pd.DataFrame(
        {
            "variant": ["a"] * 6,
            "outcome": ["held", "held", "bound_lost", "tumbling", "held", "error"],
            "controllable": [True, True, True, False, False, True],
        }
    )
    row = held_probability(table).iloc[0]
    assert (row["n"], row["held"], row["n_error"]) == (5, 3, 1)
    assert (row["n_controllable"], row["held_controllable"]) == (3, 2)
    assert_allclose(row["p_held_controllable"], 2 / 3)
    with pytest.raises(ValueError, match="before outcome classes"):
        held_probability(table.drop(columns="controllable"))


def test_reports_give_the_conditional_probability(done, tmp_path):
    camp, table, out = done
    summary = summarize(table, camp)
    assert {"held_probability", "outcome_counts"} <= set(summary)
    text = markdown_report(table, camp, [])
    assert "P(held | controllable)" in text and "p_held_controllable" in text
    folder = tmp_path / "copy"
    shutil.copytree(out, folder)
    files = write_report(table, camp, folder, worst=False)
    assert (folder / "report.md") in files
    assert json.loads((folder / "summary.json").read_text())["held_probability"]


def test_failure_map_hatches_uncontrollable_cells(done):
    import matplotlib.pyplot as plt

    _, table, _ = done
    x, y = "fault.effectiveness[1]", "fault.effectiveness[2]"
    cells = failure_map(table, x, y)
    frac = cells.set_index(["variant", x])["controllable_fraction"]
    assert (frac.xs(0.0, level=x) == 0).all() and (frac.xs(1.0, level=x) == 1).all()
    fig = failure_map_figure(cells, x, y)
    hatched = [p for ax in fig.axes for p in ax.patches if p.get_hatch()]
    assert len(hatched) == table["variant"].nunique()  # one uncontrollable cell per panel
    assert all(p.get_hatch() == "xx" for p in hatched)
    plt.close(fig)


def test_old_folder_without_outcome_columns_is_refused(done, tmp_path):
    camp, _, out = done
    old = tmp_path / "old"
    shutil.copytree(out, old)
    for f in (old / "runs").glob("*.parquet"):
        t = pq.read_table(f)
        pq.write_table(t.drop_columns(["outcome", "sigma_min", "controllable"]), f)
    with pytest.raises(ValueError, match="older ftcblocks.*new folder"):
        run_campaign(camp.with_(runs=8), old, progress=False)
    # Still readable and summarised, without the new numbers.
    table = read_runs(old)
    assert "held_probability" not in summarize(table, camp)


def test_misalignment_turns_each_column_by_a_small_rotation():
    dist = Misalignment(0.01)
    rng = run_stream(1, 0, "plant.J")
    draw = dist.sample(rng, (3, 4))
    J = dist.apply_to(DEFAULT_THRUSTER_MATRIX, draw)
    assert_allclose(np.linalg.norm(J, axis=0), np.linalg.norm(DEFAULT_THRUSTER_MATRIX, axis=0),
                    rtol=1e-14)  # fmt: skip
    for j in range(4):
        a, b = J[:, j], DEFAULT_THRUSTER_MATRIX[:, j]
        angle = np.arccos(np.clip(a @ b / (a @ a), -1, 1))
        assert angle <= np.linalg.norm(draw[:, j]) + 1e-12  # at most the rotation's angle
    R = rotation_matrix([0.1, -0.2, 0.3])
    assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert_allclose(R @ np.array([0.1, -0.2, 0.3]), [0.1, -0.2, 0.3], atol=1e-15)  # the axis
    with pytest.raises(ValueError, match="3 x m matrix"):
        dist.sample(rng, (4,))
    with pytest.raises(ValueError, match="std must be one angle"):
        Misalignment(-1.0)


def test_integers_and_variant_params_from_a_file():
    camp = campaign_from_dict(
        {
            "campaign": {"runs": 2, "t_final": 0.1},
            "variants": [
                {"name": "nominal-model", "params": {"model.J": DEFAULT_THRUSTER_MATRIX.tolist()}}
            ],
            "dispersions": {
                "plant.J": {"dist": "misalignment", "std": 0.01},
                "fault.intermittent_seed": {"dist": "integers", "low": 0, "high": 100},
            },
        }
    )  # fmt: skip
    variant = camp.variants[0]
    base = camp.base_params(camp.build_loop(variant), variant)
    assert_allclose(base["model.J"], DEFAULT_THRUSTER_MATRIX)
    draw = camp.dispersions.draw(0, base)
    seeds = draw["fault.intermittent_seed"]
    assert np.all(seeds == np.round(seeds)) and np.all((0 <= seeds) & (seeds < 100))
    assert not np.allclose(draw["plant.J"], DEFAULT_THRUSTER_MATRIX)
    with pytest.raises(ValueError, match="whole numbers"):
        Integers(0.5, 3)
    bad = Campaign(variants=(Variant("x", {}, {"model.nonsense": 1.0}),))
    with pytest.raises(ValueError, match="unknown parameter .model.nonsense."):
        bad.base_params(bad.build_loop(bad.variants[0]), bad.variants[0])
