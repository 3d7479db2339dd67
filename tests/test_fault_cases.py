"""Fault cases: the same equations as the fault library, cases by number; FDI scoring."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks.blocks.faults import ActuatorFault, actuator_fault
from ftcblocks.campaigns.dispersions import Integers
from ftcblocks.campaigns.fdi import fdi_run_metrics
from ftcblocks.fault_cases import FAULT_KINDS, fault_case, thruster_set
from ftcblocks.kernels import kernel_of
from ftcblocks.paper import paper_loop


def _outputs(block, params, times, inputs):
    k = kernel_of(block)
    p = k.layout.pack({**block.params, **params})
    x, xn = np.zeros(k.nstates), np.zeros(k.nstates)
    y, info, out = np.zeros(k.noutputs), np.zeros(3), []
    for t, u in zip(times, inputs, strict=True):
        k.output(t, x, u, p, y, info)
        out.append(y.copy())
        if k.update is not None:
            k.update(t, x, u, p, xn, info)
            x, xn = xn, x
    return np.array(out)


@pytest.mark.parametrize("kind", FAULT_KINDS)
def test_case_equals_the_fault_library(kind):
    # The case block's schedule fed to the library's own block gives the same u_a and d_l.
    sev, onset, mask = 0.4, 0.05, (1, 3)
    fault = {
        "none": ActuatorFault.healthy(4),
        "loss": ActuatorFault([1, 0.4, 1, 0.4], [0] * 4, onset=onset),
        "bias": ActuatorFault([1] * 4, [0, 0.4, 0, 0.4], onset=onset),
        "stuck": ActuatorFault([1] * 4, [0] * 4, onset=onset, stuck=[0, 1, 0, 1]),
        "drift": ActuatorFault([1] * 4, [0] * 4, onset=onset, drift=[0, 0.4, 0, 0.4]),
        "intermittent": ActuatorFault(
            [1, 0.4, 1, 0.4],
            [0] * 4,
            onset=onset,
            intermittent_window=[0, 0.02, 0, 0.02],
            intermittent_duty=[1, 0.5, 1, 0.5],
            intermittent_seed=[4, 5, 6, 7],
        ),
    }[kind]
    ref = actuator_fault(fault, lock_in_place=True)
    case = fault_case(
        kind,
        mask if kind != "none" else (),
        severity=sev,
        onset=onset,
        window=0.02,
        duty=0.5,
        seed=4,
    )
    rng = np.random.default_rng(1)
    times = np.arange(200) * 1e-3
    inputs = rng.normal(size=(200, 7))
    assert_allclose(_outputs(case, {}, times, inputs), _outputs(ref, {}, times, inputs),
                    rtol=0, atol=1e-14)  # fmt: skip


def test_case_parameters_checked():
    with pytest.raises(ValueError, match="case_kind"):
        kernel_of(fault_case()).layout.pack({**fault_case().params, "fault.case_kind": 9})
    with pytest.raises(ValueError, match="bit mask"):
        kernel_of(fault_case()).layout.pack({**fault_case().params, "fault.case_thrusters": 16})
    with pytest.raises(ValueError, match="kind"):
        fault_case("melted")
    assert thruster_set(5) == (0, 2)


def test_integers_distribution():
    rng = np.random.default_rng(0)
    v = Integers(3, 6).sample(rng, (1000,))  # [low, high)
    assert set(np.unique(v)) == {3.0, 4.0, 5.0}
    with pytest.raises(ValueError, match="low"):
        Integers(5, 3)


def test_fdi_loop_options_checked():
    with pytest.raises(ValueError, match="fdi=True"):
        paper_loop(reconfigure=True)
    with pytest.raises(ValueError, match="sampled"):
        paper_loop(fdi=True, timebase="continuous")
    loop = paper_loop(fdi=True, reconfigure=True)
    sig = loop.signals()
    assert sig["u_alloc"]["destinations"] == ["fault", "diagnosis"]
    assert "observer" in sig["u"]["destinations"] and "fault" not in sig["u"]["destinations"]


def _synthetic(alarm_at, iso, lam_hat, t_end=20.0):
    t = np.arange(0, t_end + 1e-9, 0.01)
    labels = (["alarm"] + [f"isolated[{i}]" for i in range(4)]
              + [f"lambda_hat[{i}]" for i in range(4)] + [f"u[{i}]" for i in range(4)])  # fmt: skip
    out = np.zeros((t.size, len(labels)))
    if alarm_at is not None:
        out[t >= alarm_at, 0] = 1.0
        out[t >= alarm_at, 1:5] = iso
    out[:, 5:9] = lam_hat
    out[:, 9:] = 1.5
    out[t >= 6.0, 10] = -2.5  # a peak after the onset (4 s)
    out[t < 1.0, 11] = 3.0  # and a larger one before it
    return t, labels, out


def _case(kind, mask, sev=0.5, onset=4.0):
    return {"fault.case_kind": float(kind), "fault.case_thrusters": float(mask),
            "fault.case_severity": sev, "fault.case_onset": onset, "fault.case_window": 0.5,
            "fault.case_duty": 0.5, "fault.case_seed": 0.0}  # fmt: skip


def test_fdi_scoring_definitions():
    t, lab, out = _synthetic(4.2, [0, 0, 1, 0], [1, 1, 0.52, 1])
    row = fdi_run_metrics(t, lab, out, _case(1, 4), arm_time=1.5)
    assert row["fdi_delay"] == pytest.approx(0.2, abs=1e-9)
    assert row["fdi_false_alarm"] == 0 and row["fdi_missed"] == 0
    assert row["fdi_isolated"] == 4 and row["fdi_isolation_correct"] == 1
    assert row["fdi_lambda_err"] == pytest.approx(0.02)
    assert row["fdi_free_hours"] == pytest.approx(2.5 / 3600)
    assert row["fdi_peak_thrust"] == 3.0
    assert row["fdi_peak_thrust_post"] == 2.5
    # An alarm before the onset is a false alarm; a fault-free run without one is clean.
    row = fdi_run_metrics(*_synthetic(3.0, [1, 0, 0, 0], 1.0), _case(1, 4), arm_time=1.5)
    assert row["fdi_false_alarm"] == 1 and row["fdi_missed"] == 1
    row = fdi_run_metrics(*_synthetic(None, 0, 1.0), _case(0, 1), arm_time=1.5)
    assert row["fdi_false_alarm"] == 0 and np.isnan(row["fdi_onset"])
    assert np.isnan(row["fdi_peak_thrust_post"])
    assert row["fdi_free_hours"] == pytest.approx(18.5 / 3600)


@pytest.mark.slow
def test_simulate_command_writes_fdi(tmp_path):
    import json

    from ftcblocks.studies.simulate_cmd import run

    metrics = run(tmp_path, t_final=2.0, engine="fast", fdi=True, reconfigure=True)
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["fdi"] == metrics["fdi"]
    fdi = saved["fdi"]
    assert set(fdi) >= {"detected_at", "isolated", "effectiveness_estimate", "bias_estimate"}
    assert len(fdi["effectiveness_estimate"]) == 4 and len(fdi["bias_estimate"]) == 4
    # The paper's faults act from t = 0, before the detector arms: a constant bias from the
    # start is not separable from d, so no change is there to detect within 2 s.
    assert fdi["detected_at"] is None and fdi["isolated"] == []
