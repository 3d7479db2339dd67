"""Why the flight campaign's exact-ILO loses controllable runs late, and exact-TLO-sat its
weakly controllable ones: the campaign's own draws re-run with one factor changed at a time.

    python analysis/flight_late_losses.py [--runs 400] [--from results/flight] \
        [--figure docs/_static/flight/late_losses.png]

Steps (every run is a draw of ``analysis/campaigns/flight.toml``, simulated by the campaign's
own runner, so its values are the campaign's bit for bit):

1. screen the first ``--runs`` draws with exact-ILO, exact-TLO and exact-TLO-sat (or read
   them from a finished campaign folder, ``--from``: the same runner, the same values); keep
   the controllable draws with no stuck thruster (whose draws are also those of the
   campaign before it drew stuck thrusters): the exact-ILO losses (F), as many exact-ILO
   held draws (H, the first ones), and the exact-TLO-sat losses that exact-TLO holds (S);
   the loss rate against the draw's mean effectiveness;
2. the linear picture: the return difference of the disturbance-compensation loop
   d_hat -> u -> thrust -> d_hat (:func:`return_difference`) for the gains tried below;
3. re-run F and H with exact-ILO and one factor changed (noise off, thruster lag off,
   measurement delay off, no thrust limit, l1 / l2 / l3 changed, the TLO's gains), and S
   with exact-TLO-sat and the same kind of changes: how many are held, when the rest are
   lost; and on every screened draw, exact-ILO and exact-TLO with the observer reading the
   command through the known thruster lag and measurement delay (an option, not a default);
4. on the first draw of F, the signals: the error against the band, the oscillation's
   frequency, the saturated fraction of the thrust, the observer's estimate against the
   lumped disturbance it faces (with the commanded thrust it reads: J (u_a - u) + d); on
   the first draw of S the auxiliary compensator's state.

Prints every figure it finds; with ``--figure`` draws them.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import pandas as pd

from ftcblocks import simulate
from ftcblocks.blocks.actuators import actuator_lag, transport_delay
from ftcblocks.campaigns import read_runs
from ftcblocks.campaigns.config import load_campaign
from ftcblocks.campaigns.runner import run_chunk
from ftcblocks.campaigns.spec import INITIAL_STATE
from ftcblocks.loop import Insertion
from ftcblocks.paper import paper_loop
from ftcblocks.scenarios import flight_scenario

CONFIG = os.path.join(os.path.dirname(__file__), "campaigns", "flight.toml")
ZERO3 = np.zeros(3)
LIMIT = 30.0  # the flight scenario's thrust limit


def loop_without_delay(**kwargs):
    """The campaign's loop on the flight scenario without its 4 ms measurement delay."""
    return paper_loop(**{**kwargs, "scenario": flight_scenario().with_(measurement_delay=0.0)})


def loop_without_lag(**kwargs):
    """The campaign's loop on the flight scenario without its 20 ms thruster lag."""
    return paper_loop(**{**kwargs, "scenario": flight_scenario().with_(actuator_lag=0.0)})


def loop_observer_sees_lag(**kwargs):
    """The campaign's loop with the observer reading the command through the known thruster
    lag and measurement delay (what the thrusters deliver, at the time the observer's
    measurements were taken), instead of the command itself."""
    sc = flight_scenario()
    h = kwargs.get("h", 1e-3)
    m = sc.plant.n_thrusters
    lag = actuator_lag(sc.actuator_lag, m, timebase="sampled", h=h, name="obs_lag")
    delay = transport_delay(sc.measurement_delay, m, timebase="sampled", h=h, signal="u_obs",
                            output="u_obs_del", name="obs_delay")  # fmt: skip
    ins = (
        Insertion(lag, "u", to="observer", output="u_obs", role="obs_lag"),
        Insertion(delay, "u_obs", to="observer", output="u_obs_del", role="obs_delay"),
    )
    return paper_loop(**kwargs, insertions=ins)


#: One factor changed at a time: name -> (fixed parameters added, loop factory or None).
ILO_FACTORS = {
    "as run": ({}, None),
    "noise off": ({"noise_chi1.sigma": ZERO3, "noise_chi2.sigma": ZERO3}, None),
    "lag off": ({}, loop_without_lag),
    "lag 10 ms": ({"lag.tau": np.full(4, 0.01)}, None),
    "delay off": ({}, loop_without_delay),
    "no thrust limit": ({"fault.thrust_limit": np.full(4, np.inf)}, None),
    "l3 = 0 (TLO)": ({"observer.l3": ZERO3}, None),
    "l3 = 0, no thrust limit": (
        {"observer.l3": ZERO3, "fault.thrust_limit": np.full(4, np.inf)},
        None,
    ),
    "l3 = 0, l2 = 22": ({"observer.l3": ZERO3, "observer.l2": np.full(3, 22.0)}, None),
    "l3 = 6.5": ({"observer.l3": np.full(3, 6.5)}, None),
    "l2 = 4.5": ({"observer.l2": np.full(3, 4.5)}, None),
    "l1 = 0.8": ({"observer.l1": np.full(3, 0.8)}, None),
    "observer reads lagged u": ({}, loop_observer_sees_lag),
}

#: The gains of the factors above, for the linear picture: name -> (l1, l2, l3).
GAINS = {
    "ILO (l1 0.88, l2 9, l3 13)": (0.88, 9.0, 13.0),
    "TLO (l3 = 0)": (0.88, 9.0, 0.0),
    "l3 = 0, l2 = 22": (0.88, 22.0, 0.0),
    "l3 = 6.5": (0.88, 9.0, 6.5),
    "l2 = 4.5": (0.88, 4.5, 13.0),
    "l1 = 0.8": (0.8, 9.0, 13.0),
}

SAT_FACTORS = {
    "as run": ({}, None),
    "noise off": ({"noise_chi1.sigma": ZERO3, "noise_chi2.sigma": ZERO3}, None),
    "lag off": ({}, loop_without_lag),
    "delay off": ({}, loop_without_delay),
    "k_xi = 3": ({"controller.k_xi": np.full(3, 3.0)}, None),
    "k_xi = 12": ({"controller.k_xi": np.full(3, 12.0)}, None),
    "k_xi = 60": ({"controller.k_xi": np.full(3, 60.0)}, None),
}


def campaign(runs: int):
    return load_campaign(CONFIG).with_(runs=runs)


def _variant(c, name: str) -> int:
    return [v.name for v in c.variants].index(name)


def run_table(c, variant: str, runs, *, params=None, factory=None) -> pd.DataFrame:
    """The campaign's run table for ``runs`` of ``variant``, with fixed ``params`` added."""
    changes = {}
    if params:
        changes["params"] = {**c.params, **params}
    if factory is not None:
        changes["factory"] = factory
    c2 = c.with_(**changes) if changes else c
    vi = _variant(c2, variant)
    parts = [run_chunk(c2, vi, list(runs[i : i + 50])).table for i in range(0, len(runs), 50)]
    return pd.concat(parts, ignore_index=True)


def screen(c, variant: str, n: int, folder: str | None) -> pd.DataFrame:
    """Runs 0..n-1 of ``variant``, simulated or read from a campaign folder; ``clean`` marks
    the controllable draws with no stuck thruster."""
    t = None
    if folder:
        t = read_runs(folder)
        t = t[(t["variant"] == variant) & (t["run"] < n)].reset_index(drop=True)
        if len(t) < n:
            print(f"({folder} has {len(t)} of runs 0..{n - 1} of {variant}: simulating them)")
            t = None
    if t is None:
        t = run_table(c, variant, list(range(n)))
    stuck = t[[f"fault.stuck[{i}]" for i in range(4)]].sum(axis=1)
    t["clean"] = (stuck == 0) & t["controllable"] & (t["outcome"] != "error")
    t["lam_mean"] = t[[f"fault.effectiveness[{i}]" for i in range(4)]].mean(axis=1)
    t["rms_late"] = late_rms(t)
    return t


def late_rms(t: pd.DataFrame) -> pd.Series:
    """Per run: the largest over the axes of the rms error over [10, 20] s (up to a loss)."""
    return t[[f"rmse_10_20[{i}]" for i in range(3)]].max(axis=1)


def factor_rows(c, variant: str, groups: dict, factors: dict) -> pd.DataFrame:
    rows = []
    for name, (params, factory) in factors.items():
        for gname, runs in groups.items():
            if not runs:
                continue
            t = run_table(c, variant, runs, params=params, factory=factory)
            lost = t[t["outcome"] != "held"]
            rows.append(
                {
                    "factor": name,
                    "draws": gname,
                    "n": len(t),
                    "held": int((t["outcome"] == "held").sum()),
                    "loss t min": float(lost["loss_time"].min()) if len(lost) else np.nan,
                    "loss t q50": float(lost["loss_time"].median()) if len(lost) else np.nan,
                    "rms e 10-20 q50": float(late_rms(t).median()),
                    "max|u| q50": float(t["max_abs_u"].median()),
                }
            )  # fmt: skip
    return pd.DataFrame(rows)


def return_difference(l1, l2, l3, lam, *, q=16.0, h=1e-3, n_delay=20, tau=0.02, d_steps=4,
                      f_max=50.0, observer_sees_lag=False):  # fmt: skip
    """min over frequency of abs(1 - G), G the loop d_hat -> u -> thrust -> d_hat; (value, Hz).

    The sampled observer of one axis (Euler step h, learning delay N = n_delay samples)
    estimates d_l from x~2: x~2 (z - 1 + h q) = h (d_l - d_hat), d_hat (1 - l1 z^-N) =
    (l2 + l3 z^-N) x~2, so d_hat = H(z) d_l.  The controller cancels d_hat (u contains
    -J^+ d_hat); the observer reads the command u, the plant gets it through the thruster lag
    (1 - a)/(z - a), a = exp(-h/tau), with effectiveness lam, and the observer sees it
    d_steps samples late (the measurement delay): d_l = (lam L(z) z^-d - 1) u, so the loop
    is G = H(z) (1 - lam L(z) z^-d).  A return difference near 0 is a loop near its
    stability limit; the frequency is where it is smallest (between 0.05 Hz and f_max).
    With ``observer_sees_lag`` the observer reads L(z) z^-d u instead of u (the option of
    :func:`loop_observer_sees_lag`): d_l = (lam - 1) L(z) z^-d u, G = H(z) (1 - lam) L z^-d.
    Returns (min abs(1 - G), its frequency [Hz], max abs(H), its frequency [Hz]).
    """
    f = np.linspace(0.05, f_max, 40000)
    z = np.exp(2j * np.pi * f * h)
    zn = z**-n_delay
    H = h * (l2 + l3 * zn) / ((1 - l1 * zn) * (z - 1 + h * q) + h * (l2 + l3 * zn))
    a = np.exp(-h / tau) if tau > 0 else 0.0
    L = (1 - a) / (z - a) if tau > 0 else np.ones_like(z)
    seen = L * z**-d_steps
    rd = np.abs(1 - H * ((1 - lam) * seen if observer_sees_lag else 1 - lam * seen))
    k = int(np.argmin(rd))
    return float(rd[k]), float(f[k]), float(np.abs(H).max()), float(f[np.argmax(np.abs(H))])


_BUILT: dict = {}


def run_params(c, variant: str, run: int, *, factory=None) -> tuple:
    """(loop, parameter values) of one run of the campaign, as its runner gives them."""
    v = c.variants[_variant(c, variant)]
    c2 = c if factory is None else c.with_(factory=factory)
    key = (c2.fingerprint(), variant)
    if key not in _BUILT:  # one loop per variant: it keeps its compiled diagram
        loop = c2.build_loop(v)
        _BUILT[key] = (loop, c2.base_params(loop, v))
    loop, base = _BUILT[key]
    p = {k: base[k] for k in c2.fixed_params(v)}
    p.update(c2.dispersions.apply(c2.dispersions.draw(run, base), base))
    p.pop(INITIAL_STATE, None)
    return loop, p


def signals(resp, base: str) -> np.ndarray:
    labels = list(resp.output_labels)
    return np.asarray(resp.outputs[[i for i, s in enumerate(labels) if s.startswith(base + "[")]])


def oscillation(t, x, t0, t1):
    """Dominant frequency [Hz] and rms of each row of x over [t0, t1] (mean removed)."""
    w = (t >= t0) & (t <= t1)
    y = x[:, w] - x[:, w].mean(axis=1, keepdims=True)
    f = np.fft.rfftfreq(int(w.sum()), t[1] - t[0])
    spec = np.abs(np.fft.rfft(y, axis=1))
    return f[1 + np.argmax(spec[:, 1:], axis=1)], np.sqrt((y**2).mean(axis=1))


def fmt(frame: pd.DataFrame) -> str:
    return frame.to_string(index=False, float_format=lambda v: f"{v:.3g}")


def ilo_signals(c, run: int) -> dict:
    """One lost draw of exact-ILO, as run and with single changes: its signals, printed."""
    cases = {
        "as run": ILO_FACTORS["as run"],
        "noise off": ILO_FACTORS["noise off"],
        "no thrust limit": ILO_FACTORS["no thrust limit"],
        "l3 = 0 (TLO)": ILO_FACTORS["l3 = 0 (TLO)"],
        "observer reads lagged u": ILO_FACTORS["observer reads lagged u"],
    }
    out = {}
    print(f"\nexact-ILO, draw {run} (its signals; e is the true error):")
    for name, (extra, factory) in cases.items():
        loop, par = run_params(c, "exact-ILO", run, factory=factory)
        J = np.asarray(par["plant.J"])
        r = simulate(loop, c.t_final, params={**par, **extra}, on_violation="truncate")
        t = np.asarray(r.time)
        s = {k: signals(r, k) for k in ("e", "bound_hi", "u", "ua", "dhat", "d")}
        s["t"] = t
        # The lumped disturbance the observer faces: it reads the commanded u, the plant
        # gets u_a (lagged, saturated, faulty).
        s["dl_obs"] = J @ (s["ua"] - s["u"]) + s["d"]
        out[name] = s
        t1 = t[-1]
        t0 = max(2.0, t1 - 8.0)
        freq, rms = oscillation(t, s["e"], t0, t1)
        if t1 - t0 < 2.0:  # too short a window to name a frequency (resolution 1/window)
            freq = np.full(3, np.nan)
        w = (t >= t0) & (t <= t1)
        sat = (np.abs(s["ua"][:, w]) >= LIMIT - 1e-9).mean()
        est = s["dhat"][:, w] - s["dl_obs"][:, w]
        dl = np.sqrt((s["dl_obs"][:, w] ** 2).mean())
        print(f"  {name:24s} t_end {t1:6.3f} s; e over [{t0:.1f}, {t1:.1f}] s: rms "
              f"{np.array2string(rms, precision=3)} rad, peak at "
              f"{np.array2string(freq, precision=2)} Hz; thrust at the limit "
              f"{100 * sat:.0f} % of samples; rms of J(u_a - u) + d {dl:.1f}, of d_hat - it "
              f"{np.sqrt((est**2).mean()):.1f}")  # fmt: skip
    return out


def sat_measures(c, runs) -> pd.DataFrame:
    """Per run of exact-TLO-sat: how long the live and the dead (outage) thrusters are
    commanded beyond the limit, how long a thruster delivers at the limit, how large the
    compensator state xi grows before the last half second and in it."""
    rows = []
    for run in runs:
        loop, par = run_params(c, "exact-TLO-sat", run)
        r = simulate(loop, c.t_final, params=par, on_violation="truncate", return_states=True)
        t = np.asarray(r.time)
        dt = t[1] - t[0]
        u, ua = signals(r, "u"), signals(r, "ua")
        dead = np.asarray(par["fault.effectiveness"]) == 0
        beyond = np.abs(u) > LIMIT
        xi_rows = [i for i, lab in enumerate(loop.state_labels) if "_xi[" in lab]
        xi = np.linalg.norm(np.asarray(r.states)[xi_rows], axis=0)
        early = t < t[-1] - 0.5
        rows.append(
            {
                "run": run,
                "t_end": t[-1],
                "sigma_min": np.nan,
                "u>limit, live [s]": beyond[~dead].any(axis=0).sum() * dt,
                "u>limit, outage [s]": beyond[dead].any(axis=0).sum() * dt if dead.any() else 0,
                "u_a at limit [s]": (np.abs(ua) >= LIMIT - 1e-9).any(axis=0).sum() * dt,
                "max |xi| to t_end-0.5": xi[early].max() if early.any() else np.nan,
                "max |xi|": xi.max(),
            }
        )
    return pd.DataFrame(rows)


def sat_signals(c, run: int) -> dict:
    """One exact-TLO-sat loss held by exact-TLO: the compensator state and the saturation."""
    out = {}
    for variant in ("exact-TLO-sat", "exact-TLO"):
        loop, par = run_params(c, variant, run)
        r = simulate(loop, c.t_final, params=par, on_violation="truncate", return_states=True)
        s = {k: signals(r, k) for k in ("e", "bound_hi", "ua", "u")}
        s["t"] = np.asarray(r.time)
        xi = [i for i, lab in enumerate(loop.state_labels) if "_xi[" in lab]
        s["xi"] = np.asarray(r.states)[xi] if xi else np.zeros((3, s["t"].size))
        out[variant] = s
    return out


def linear_part() -> None:
    """The return difference of the compensation loop for the gains and changes tried."""
    rows = []
    for name, (l1, l2, l3) in GAINS.items():
        for lam in (1.0, 0.75, 0.5):
            rd, f, hmax, fh = return_difference(l1, l2, l3, lam)
            rows.append({"gains": name, "lam": lam, "min |1 - G|": rd, "at Hz": f,
                         "max |H|": hmax, "at Hz ": fh})  # fmt: skip
    for note, kw in (("lag 10 ms", {"tau": 0.01}), ("lag off", {"tau": 0.0}),
                     ("delay off", {"d_steps": 0})):  # fmt: skip
        rd, f, _, _ = return_difference(*GAINS["ILO (l1 0.88, l2 9, l3 13)"], 1.0, **kw)
        rows.append({"gains": f"ILO, {note}", "lam": 1.0, "min |1 - G|": rd, "at Hz": f})
    for name in ("ILO (l1 0.88, l2 9, l3 13)", "TLO (l3 = 0)"):
        for lam in (1.0, 0.75, 0.5, 0.0):
            rd, f, _, _ = return_difference(*GAINS[name], lam, observer_sees_lag=True)
            rows.append({"gains": f"{name}, observer reads lagged u", "lam": lam,
                         "min |1 - G|": rd, "at Hz": f})  # fmt: skip
    print("\nthe disturbance-compensation loop (return difference; 0 = stability limit):")
    print(fmt(pd.DataFrame(rows).astype(object).fillna("")))


def ilo_part(c, tabs, args) -> None:
    ilo = tabs["exact-ILO"]
    clean_runs = ilo.loc[ilo["clean"], "run"].tolist()
    clean = ilo[ilo["clean"]]
    F = clean.loc[clean["outcome"] != "held", "run"].tolist()
    H = clean.loc[clean["outcome"] == "held", "run"].tolist()[: args.held or len(F)]
    lost = clean[clean["outcome"] != "held"]
    print(f"exact-ILO, first {args.runs} draws: {len(clean)} controllable without a stuck "
          f"thruster, {len(F)} lost (loss time min {lost['loss_time'].min():.2f} s, median "
          f"{lost['loss_time'].median():.2f} s; axis counts "
          f"{lost['loss_axis'].value_counts().sort_index().to_dict()})")  # fmt: skip
    print(f"  sigma_min median: lost {lost['sigma_min'].median():.3f}, all "
          f"{clean['sigma_min'].median():.3f}")  # fmt: skip
    bins = pd.cut(clean["lam_mean"], [0, 0.6, 0.7, 0.8, 0.9, 1.0])
    tlo = tabs["exact-TLO"].set_index("run").loc[clean_runs]
    by = clean.assign(lost=clean["outcome"] != "held", rms_tlo=tlo["rms_late"].to_numpy())
    by = by.groupby(bins, observed=True).agg(
        n=("lost", "size"), lost=("lost", "sum"), ilo_rms_e_10_20=("rms_late", "median"),
        tlo_rms_e_10_20=("rms_tlo", "median"),
    )  # fmt: skip
    by["loss rate"] = by["lost"] / by["n"]
    print("  by the draw's mean effectiveness (rms e over 10-20 s: max over axes, median; for"
          " a lost run up to its loss):")  # fmt: skip
    print(by.to_string(float_format=lambda v: f"{v:.3g}"))

    linear_part()
    ilo_rows = factor_rows(c, "exact-ILO", {"F (lost)": F, "H (held)": H}, ILO_FACTORS)
    print("\nexact-ILO, one factor changed at a time:")
    print(fmt(ilo_rows))
    print("\nthe option on every screened clean draw (observer reads the lagged, delayed u):")
    for variant in ("exact-ILO", "exact-TLO"):
        base = tabs[variant].set_index("run").loc[clean_runs]
        opt = run_table(c, variant, clean_runs, factory=loop_observer_sees_lag)
        print(f"  {variant}: held {int((base['outcome'] == 'held').sum())} of {len(clean_runs)}"
              f" as run, {int((opt['outcome'] == 'held').sum())} with the option; median peak "
              f"command {base['max_abs_u'].median():.0f} -> {opt['max_abs_u'].median():.0f}; "
              f"median rms e over 10-20 s {base['rms_late'].median():.3g} -> "
              f"{late_rms(opt).median():.3g}")  # fmt: skip
    sig = ilo_signals(c, F[0])
    if args.figure:
        ilo_figure(sig, F[0], ilo_rows).savefig(args.figure, dpi=110, bbox_inches="tight")
        print("wrote", args.figure)


def sat_part(c, tabs, args) -> None:
    sat, plain = tabs["exact-TLO-sat"].set_index("run"), tabs["exact-TLO"].set_index("run")
    both = sat.index[sat["clean"]]
    held_sat, held_plain = sat["outcome"] == "held", plain["outcome"] == "held"
    S = [r for r in both if not held_sat[r] and held_plain[r]]
    back = [r for r in both if held_sat[r] and not held_plain[r]]
    HS = [r for r in both if held_sat[r] and held_plain[r]][: max(len(S), 10)]
    print(f"\nexact-TLO-sat, first {args.runs} draws: {len(both)} clean, lost "
          f"{int((~held_sat[both]).sum())}; {len(S)} lost that exact-TLO holds (S), "
          f"{len(back)} the other way; sigma_min median over S "
          f"{sat.loc[S, 'sigma_min'].median():.3f}, over all clean "
          f"{sat.loc[both, 'sigma_min'].median():.3f}; loss times "
          f"{np.round(sat.loc[S, 'loss_time'].to_numpy(), 2)}")  # fmt: skip
    if not S:
        return
    meas = pd.concat([sat_measures(c, S).assign(draws="S (lost)"),
                      sat_measures(c, HS).assign(draws="held by both")])  # fmt: skip
    meas["sigma_min"] = sat.loc[meas["run"], "sigma_min"].to_numpy()
    print("  per draw (the saturation-aware loop):")
    print(fmt(meas))
    print("  medians:")
    print(fmt(meas.drop(columns="run").groupby("draws").median().reset_index()))
    sat_rows = factor_rows(c, "exact-TLO-sat", {"S": S, "held by both": HS}, SAT_FACTORS)
    print(fmt(sat_rows))
    for run in S[:2]:
        sig = sat_signals(c, run)
        a, b = sig["exact-TLO-sat"], sig["exact-TLO"]
        n = min(a["t"].size, b["t"].size)
        beyond = (np.abs(a["u"]) > LIMIT).any(axis=0)
        differ = (np.abs(a["e"][:, :n] - b["e"][:, :n]) > 1e-9).any(axis=0)
        k = int(np.searchsorted(a["t"], 6.5))
        print(f"  draw {run}: first command beyond the limit at {a['t'][beyond.argmax()]:.3f} s, "
              f"the two laws' errors differ from {a['t'][differ.argmax()]:.3f} s; peak command "
              f"per thruster, paper's law {np.abs(b['u']).max(axis=1).round(0)}; at 6.5 s "
              f"e = {a['e'][:, k].round(3)} (saturation-aware), {b['e'][:, k].round(3)} "
              f"(paper's), band {a['bound_hi'][0, k]:.3f}")  # fmt: skip
    if args.sat_figure:
        sig = sat_signals(c, S[0])
        sat_figure(sig, S[0], meas).savefig(args.sat_figure, dpi=110, bbox_inches="tight")
        print("wrote", args.sat_figure)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=400, help="draws screened (from run 0)")
    p.add_argument("--from", dest="folder", default=None,
                   help="read the screen from this finished campaign folder")  # fmt: skip
    p.add_argument("--part", choices=("linear", "ilo", "sat", "all"), default="all")
    p.add_argument("--held", type=int, default=None, help="held draws re-run (default |F|)")
    p.add_argument("--figure", default=None, help="the exact-ILO figure")
    p.add_argument("--sat-figure", default=None, help="the exact-TLO-sat figure")
    args = p.parse_args(argv)
    pd.set_option("display.width", 220)
    if args.part == "linear":  # no simulation
        linear_part()
        return
    c = campaign(max(args.runs, 1))
    start = time.perf_counter()
    names = {"ilo": ("exact-ILO", "exact-TLO"), "sat": ("exact-TLO", "exact-TLO-sat")}
    wanted = names[args.part] if args.part != "all" else ("exact-ILO", "exact-TLO", "exact-TLO-sat")
    tabs = {v: screen(c, v, args.runs, args.folder) for v in wanted}
    if args.part in ("ilo", "all"):
        ilo_part(c, tabs, args)
    if args.part in ("sat", "all"):
        sat_part(c, tabs, args)
    print(f"\n(elapsed {time.perf_counter() - start:.0f} s)")


def ilo_figure(sig, run, rows):
    import matplotlib.pyplot as plt

    fig, (a, b, d) = plt.subplots(1, 3, figsize=(16, 4.2))
    s = sig["as run"]
    ax = int(np.argmax(np.abs(s["e"][:, -1])))
    for name, r in sig.items():
        a.plot(r["t"], r["e"][ax], lw=0.6, label=name)
    a.plot(s["t"], s["bound_hi"][ax], "k--", lw=0.8, label="band")
    a.plot(s["t"], -s["bound_hi"][ax], "k--", lw=0.8)
    a.set_ylim(-0.35, 0.35)
    a.set_xlabel("t [s]")
    a.set_ylabel(f"e[{ax}] [rad]")
    a.set_title(f"exact-ILO, draw {run}: one change at a time", fontsize=9)
    a.legend(fontsize=7, ncol=2)
    w = (s["t"] > 12) & (s["t"] < 13)
    b.plot(s["t"][w], s["u"][1, w], lw=0.8, label="u[1] commanded")
    b.plot(s["t"][w], s["ua"][1, w], lw=0.8, label="u_a[1] delivered (limit 30)")
    b.plot(s["t"][w], s["dhat"][0, w], lw=0.8, label="d_hat[0]")
    b.plot(s["t"][w], s["dl_obs"][0, w], lw=0.8, label="(J (u_a - u) + d)[0]")
    b.set_xlabel("t [s]")
    b.set_title("as run: the cycle through the observer", fontsize=9)
    b.legend(fontsize=7)
    f = rows[rows["draws"] == "F (lost)"].reset_index(drop=True)
    h = rows[rows["draws"] == "H (held)"].reset_index(drop=True)
    xs = np.arange(len(f))
    d.bar(xs - 0.2, f["held"] / f["n"], 0.4, label=f"F: {int(f['n'][0])} draws lost as run")
    d.bar(xs + 0.2, h["held"] / h["n"], 0.4, label=f"H: {int(h['n'][0])} draws held as run")
    d.set_xticks(xs, f["factor"], rotation=40, ha="right", fontsize=7)
    d.set_ylabel("fraction held")
    d.set_title("exact-ILO: one factor changed at a time", fontsize=9)
    d.legend(fontsize=7)
    fig.tight_layout()
    return fig


def sat_figure(sig, run, meas):
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.2))
    for variant, r in sig.items():
        a.plot(r["t"], np.abs(r["e"]).max(axis=0), lw=0.7, label=f"max |e| {variant}")
        if variant.endswith("-sat"):
            a.plot(r["t"], np.linalg.norm(r["xi"], axis=0), lw=0.7, label=f"|xi| {variant}")
            a.plot(r["t"], r["bound_hi"][0], "k--", lw=0.8, label="band")
    a.set_yscale("log")
    a.set_xlabel("t [s]")
    a.set_title(f"draw {run}: lost with the saturation-aware law, held without", fontsize=9)
    a.legend(fontsize=7)
    cols = ["u>limit, live [s]", "u>limit, outage [s]", "u_a at limit [s]"]
    xs = np.arange(len(cols))
    groups = list(meas.groupby("draws"))
    for k, (name, g) in enumerate(groups):
        b.bar(xs + (k - 0.5) * 0.4, g[cols].median().to_numpy(), 0.4, label=f"{name} (median)")
    b.set_xticks(xs, cols, fontsize=8)
    b.set_ylabel("time [s]")
    b.set_title("exact-TLO-sat: commands beyond the limit, by thruster", fontsize=9)
    b.legend(fontsize=7)
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    main()
