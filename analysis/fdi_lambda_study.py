"""Why λ̂ of a lost thruster was wrong in the passive loop: the diagnosis replayed on
recorded d̂, on d̂ with its noise swapped, and on noise-free d̂.

    python analysis/fdi_lambda_study.py --runs 40

1. ``--runs`` passive runs of the diagnosis campaign's loop
   (:func:`ftcblocks.fault_cases.fdi_study_loop`: the paper's disturbance, rate-gyro noise with
   seeds 3·10**6 + i, disjoint from the campaigns' and the threshold design's): a loss of
   thruster i mod 4, λ uniform in [0, 0.7], onset uniform in [2, 12] s (generator seed
   20261223).  d̂, u and the true lumped disturbance d_l are recorded every sample.  In the
   passive loop the diagnosis does not act on the loop, so the block replayed offline on
   the recorded d̂ and u reproduces the loop's λ̂ exactly (checked: ``replay == loop``).
2. The block is replayed, with the change model after the alarm (the default) and without
   it (``change_model=False``, the no-change regression of the earlier code), on
   ``own``: the recorded d̂; ``swapped``: G[d_l] plus the noise d̂ − G[d_l] of the next
   run (the same statistics, independent of this run's u: no closed-loop correlation);
   ``noise-free``: G[d_l], G the observer's error dynamics (an exact copy, written out
   here); ``noise-free, d frozen``: G[d_l − d + d(onset)], the disturbance held at its
   value at the onset (the thrust stays the recorded one, which cancels the varying d).
   Printed per case: the fraction of runs with abs(λ̂ − λ) <= 0.05 five seconds after the
   onset, the median error and the median of error / reported spread.
3. The noise d̂ − G[d_l] before the onset, prewhitened by 1 − l₁ z⁻ᴺ (the block's
   whitening): its lag-N autocorrelation, and after the further 1/(1 + c z⁻ᴺ),
   c = l₂/l₃, of the learning law's moving-average part l₂ χ̃₂(t) + l₃ χ̃₂(t − Tᵢ).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ftcblocks.blocks.diagnosis import DiagnosisSettings, fault_diagnosis
from ftcblocks.blocks.observers import LearningObserverGains
from ftcblocks.campaigns.runner import simulate_runs
from ftcblocks.fault_cases import FAULT_KINDS, fdi_study_loop
from ftcblocks.kernels import kernel_of

H = 1e-3


def observer_copy(w: np.ndarray, gains: LearningObserverGains) -> np.ndarray:
    """The sampled learning observer's error dynamics d_l → d̂ run on w (steps × 3)."""
    n_delay = int(round(gains.delay / H))
    q, l1, l2, l3 = (np.asarray(g, float) for g in (gains.q, gains.l1, gains.l2, gains.l3))
    out = np.zeros_like(w)
    e = np.zeros(3)
    e_hist, v_hist = np.zeros((n_delay, 3)), np.zeros((n_delay, 3))
    for n in range(w.shape[0]):
        ring = n % n_delay
        val = l1 * v_hist[ring] + l2 * e + l3 * e_hist[ring]
        out[n] = val
        v_hist[ring], e_hist[ring] = val, e
        e = e + H * (w[n] - val - q * e)
    return out


def replay(dhat: np.ndarray, u: np.ndarray, settings: DiagnosisSettings) -> dict:
    """The diagnosis block run offline on d̂ and u (outputs before each sample's update,
    as the loop records them)."""
    blk = fault_diagnosis(settings)
    k = kernel_of(blk)
    p = k.layout.pack(blk.params)
    x, xn = np.zeros(k.nstates), np.zeros(k.nstates)
    y, info = np.zeros(k.noutputs), np.zeros(3)
    rows = np.empty((dhat.shape[0], k.noutputs))
    none = np.zeros(0)
    for n in range(dhat.shape[0]):
        k.output(n * H, x, none, p, y, info)
        rows[n] = y
        k.update(n * H, x, np.concatenate([dhat[n], u[n]]), p, xn, info)
        x, xn = xn, x
    return {"lam": rows[:, 7:11], "std": rows[:, 15:19]}


def record(n_runs: int, t_final: float) -> dict:
    loop = fdi_study_loop()
    rng = np.random.default_rng(20261223)
    idx = np.arange(n_runs)
    batch = {
        "noise.seed": 3 * 10**6 + idx.astype(float),
        "fault.case_kind": np.full(n_runs, float(FAULT_KINDS.index("loss"))),
        "fault.case_thrusters": 2.0 ** (idx % 4),
        "fault.case_severity": rng.uniform(0.0, 0.7, n_runs),
        "fault.case_onset": rng.uniform(2.0, 12.0, n_runs),
        "fault.case_seed": np.zeros(n_runs),
    }
    res = simulate_runs(loop, t_final, params_batch=batch, n_runs=n_runs,
                        signals=["dhat", "u", "d_l", "d", "lambda_hat"], output_step=H)  # fmt: skip
    lab = res.output_labels

    def block(base):
        return res.outputs[:, [i for i, s in enumerate(lab) if s.split("[")[0] == base], :]

    return {"time": res.time, "dhat": block("dhat"), "u": block("u"), "d_l": block("d_l"),
            "d": block("d"), "lambda_hat": block("lambda_hat"), **batch}  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=40)
    ap.add_argument("--t-final", type=float, default=18.0)
    args = ap.parse_args(argv)
    start = time.perf_counter()
    rec = record(args.runs, args.t_final)
    t = rec["time"]
    gains = LearningObserverGains()
    n_delay = int(round(gains.delay / H))
    clean = [observer_copy(rec["d_l"][:, :, r], gains) for r in range(args.runs)]
    noise = [rec["dhat"][:, :, r] - clean[r] for r in range(args.runs)]

    def frozen(r):
        d = rec["d"][:, :, r]
        k_on = int(np.searchsorted(t, rec["fault.case_onset"][r]))
        return rec["d_l"][:, :, r] - d + d[k_on]

    models = {"change model": DiagnosisSettings(),
              "no-change model": DiagnosisSettings(change_model=False)}  # fmt: skip
    cases = {
        "own": lambda r: rec["dhat"][:, :, r],
        "swapped": lambda r: clean[r] + noise[(r + 1) % args.runs],
        "noise-free": lambda r: clean[r],
        "noise-free, d frozen": lambda r: observer_copy(frozen(r), gains),
    }
    worst_replay = 0.0
    for mname, settings in models.items():
        for cname, dhat_of in cases.items():
            err, ratio = [], []
            for r in range(args.runs):
                j = int(round(np.log2(rec["fault.case_thrusters"][r])))
                lam = rec["fault.case_severity"][r]
                i5 = int(np.searchsorted(t, rec["fault.case_onset"][r] + 5.0 - 1e-9))
                out = replay(dhat_of(r), rec["u"][:, :, r], settings)
                if cname == "own" and mname == "change model":
                    worst_replay = max(worst_replay, float(np.nanmax(
                        np.abs(out["lam"] - rec["lambda_hat"][:, :, r]))))  # fmt: skip
                e = abs(out["lam"][i5, j] - lam)
                err.append(e)
                ratio.append(e / out["std"][i5, j])
            err = np.array(err)
            print(f"{mname:16s} {cname:20s}: |err| <= 0.05 in {np.mean(err <= 0.05):.3f}, "
                  f"median {np.median(err):.3f}, median |err|/sigma {np.median(ratio):.2f}",
                  flush=True)  # fmt: skip
    print(f"replay == loop (change model, own d-hat): max abs difference {worst_replay:.3g}")
    l1, l2, l3 = (float(np.asarray(g).reshape(-1)[0]) for g in (gains.l1, gains.l2, gains.l3))
    c = l2 / l3 if abs(l2) <= abs(l3) else l3 / l2
    ac_ar, ac_arma = [], []
    for r in range(args.runs):
        sel = (t >= 1.0) & (t < rec["fault.case_onset"][r])
        v = noise[r][sel]
        w = v[n_delay:] - l1 * v[:-n_delay]
        wa = w.copy()
        for k in range(n_delay, wa.shape[0]):
            wa[k] = w[k] - c * wa[k - n_delay]
        for z, acc in ((w, ac_ar), (wa, ac_arma)):
            z = z - z.mean(axis=0)
            acc.append(np.mean(z[:-n_delay] * z[n_delay:], axis=0) / z.var(axis=0))
    print(f"noise d-hat - G[d_l] before the onset, lag-N autocorrelation per axis: after "
          f"1 - l1 z^-N {np.round(np.mean(ac_ar, axis=0), 3)} (l2 l3/(l2^2 + l3^2) = "
          f"{l2 * l3 / (l2**2 + l3**2):.3f}); after also 1/(1 + {c:.3f} z^-N) "
          f"{np.round(np.mean(ac_arma, axis=0), 3)}")  # fmt: skip
    print(f"wall time {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
