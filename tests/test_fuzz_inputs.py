"""Property-based fuzzing of what users write: scenario files, campaign files, ``--set``.

Whatever the text, the console command never ends in a traceback: it exits 0 (ran), 1 (ran,
and the run stopped: bound lost or diverged) or 2 (refused), and a refusal is one line on
stderr.  Derandomized and with a bounded number of examples, so the run is reproducible and
short; the values are drawn around the schema (real keys, close typos, wrong types,
non-finite and out-of-range numbers), where the checks live.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ftcblocks.cli import main


def fuzz(examples: int):
    """Derandomized settings with ``examples`` examples (each run is a few steps)."""
    return settings(
        derandomize=True,
        max_examples=examples,
        deadline=None,
        database=None,
        suppress_health_check=[HealthCheck.too_slow],
    )


def _cli(argv: list[str]) -> tuple[int, str]:
    """Run the command in-process: (exit code, stderr); any exception escapes (a failure)."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse (a bad option, --help)
            code = exc.code
    return code, err.getvalue()


def _check(code, err: str) -> None:
    assert code in (0, 1, 2), (code, err)
    assert "Traceback" not in err, err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("ftcblocks"), err


# --- values, and a small TOML writer (the standard library only reads TOML) -----------------

#: Text without lone surrogates (which no UTF-8 file can hold).
_CHARS = st.characters(blacklist_categories=("Cs",))
_NUMBERS = st.one_of(
    st.floats(-10, 10),
    st.sampled_from([0.0, -1.0, 1.0, 0.5, 1e30, -1e30, math.nan, math.inf, -math.inf]),
    st.integers(-3, 5),
)
_SCALARS = st.one_of(_NUMBERS, st.booleans(), st.text(_CHARS, max_size=6))
_VALUES = st.one_of(
    _SCALARS,
    st.lists(_NUMBERS, max_size=5),
    st.lists(st.lists(_NUMBERS, min_size=1, max_size=4), max_size=4),
    st.lists(_SCALARS, max_size=3),
)


def _string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ch == "\x7f":
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_string(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    return "[" + ", ".join(_toml_value(x) for x in v) + "]"


def _toml(doc: dict) -> str:
    top = [f"{_string(k)} = {_toml_value(v)}" for k, v in doc.items() if not _is_table(v)]
    lines = top[:]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += ["", f"[{_string(k)}]"]
            lines += [f"{_string(a)} = {_toml_value(b)}" for a, b in v.items()]
        elif _is_table(v):
            for t in v:
                lines += ["", f"[[{_string(k)}]]"]
                lines += [f"{_string(a)} = {_toml_value(b)}" for a, b in t.items()]
    return "\n".join(lines) + "\n"


def _is_table(v) -> bool:
    return isinstance(v, dict) or (
        isinstance(v, list) and bool(v) and all(isinstance(t, dict) for t in v)
    )


def _keys(real: list[str]) -> st.SearchStrategy[str]:
    """Real keys, and close typos of them (a letter dropped or doubled), and anything."""
    typo = st.sampled_from(real).map(lambda k: k[:-1] if len(k) > 1 else k + k)
    exact = st.sampled_from(real)
    return st.one_of(exact, exact, exact, typo, st.text(_CHARS, min_size=1, max_size=6))


# --- scenario files ------------------------------------------------------------------------

_FIELDS = {
    "fault": ["effectiveness", "bias", "onset", "ramp", "drift", "stuck"],
    "plant": ["inertia", "omega0", "sigma", "J"],
    "performance": ["phi0", "phi_inf", "delta", "lower", "upper"],
    "observer_gains": ["q", "l1", "l2", "l3", "delay"],
    "controller_gains": ["lambda1", "lambda2", "nu", "robust", "epsilon"],
}
_SIGNALS = {
    "reference": ["paper", "constant", "harmonic", "sine"],
    "disturbance": ["paper", "zero", "constant", "harmonic"],
}
_SIGNAL_FIELDS = ["value", "offset", "cos", "sin", "frequency", "phase"]


@st.composite
def scenario_docs(draw) -> dict:
    doc: dict = {}
    for key in draw(st.lists(_keys(["name", "chi1_0", "chi2_0", "t_final"]), max_size=2)):
        doc[key] = draw(_VALUES)
    if draw(st.booleans()):
        doc["base"] = draw(st.sampled_from(["paper", "as-printed", "nope", 3]))
    for table in draw(st.lists(st.sampled_from(sorted(_FIELDS)), max_size=2, unique=True)):
        keys = draw(st.lists(_keys(_FIELDS[table]), min_size=1, max_size=2, unique=True))
        doc[table] = {k: draw(_VALUES) for k in keys}
    for table in draw(st.lists(st.sampled_from(sorted(_SIGNALS)), max_size=1)):
        sig = {"kind": draw(st.sampled_from(_SIGNALS[table]))}
        for k in draw(st.lists(_keys(_SIGNAL_FIELDS), max_size=2, unique=True)):
            sig[k] = draw(_VALUES)
        doc[table] = sig
    return doc


@fuzz(25)
@given(doc=scenario_docs())
def test_scenario_files_never_end_in_a_traceback(doc):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(_toml(doc), encoding="utf-8")
        args = ["--t-final", "0.003", "--engine", "fast", "--out", str(Path(tmp) / "o")]
        _check(*_cli(["simulate", "--scenario", str(path), *args]))


@fuzz(20)
@given(text=st.text(max_size=40))
def test_any_text_as_a_scenario_file_is_refused_in_one_line(text):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "s.toml"
        path.write_text(text, encoding="utf-8")
        code, err = _cli(["simulate", "--scenario", str(path), "--t-final", "0.003",
                          "--engine", "fast", "--out", str(Path(tmp) / "o")])  # fmt: skip
        _check(code, err)


# --- --set values --------------------------------------------------------------------------

_SET_KEYS = [
    "fault.effectiveness",
    "fault.bias",
    "fault.onset",
    "observer.l1",
    "controller.nu",
    "performance.phi0",
    "plant.J",
    "model.omega0",
]


@fuzz(30)
@given(
    items=st.lists(
        st.tuples(
            _keys(_SET_KEYS),
            st.one_of(_VALUES.map(_toml_value), st.text(_CHARS, max_size=8)),
            st.sampled_from(["=", "", "=="]),
        ),
        min_size=1,
        max_size=2,
    )
)
def test_set_values_never_end_in_a_traceback(items):
    argv = ["simulate", "--t-final", "0.003", "--engine", "fast"]
    for key, text, sep in items:
        argv += ["--set", f"{key}{sep}{text}"]
    with tempfile.TemporaryDirectory() as tmp:
        _check(*_cli([*argv, "--out", str(Path(tmp) / "o")]))


# --- campaign files ------------------------------------------------------------------------

_CAMPAIGN = {
    "campaign": {"runs": 2, "seed": 1, "t_final": 0.02, "chunk_size": 2, "output_step": 0.01},
    "loop": {"factory": "paper_loop"},
    "variants": [{"name": "a"}],
    "dispersions": {"fault.onset": {"dist": "uniform", "low": 0.0, "high": 0.01}},
}
#: Where a mutation goes: (section, key) → the values drawn there.  Values that would make
#: a valid campaign long (many runs, a long horizon) are kept small: the property is about
#: refusals, and the valid runs must stay a few steps.
_SMALL = st.one_of(st.sampled_from([0, -1, 1, 2, 1.5, "2", True, math.nan, math.inf]))
_MUTATIONS = st.one_of(
    st.tuples(st.just("campaign"), _keys(["runs", "chunk_size", "seed"]), _SMALL),
    st.tuples(
        st.just("campaign"),
        _keys(["t_final", "output_step"]),
        st.sampled_from([0.0, -1.0, 0.01, 0.0015, math.nan, math.inf, "x", 1e-9]),
    ),
    st.tuples(st.just("campaign"), _keys(["engine", "name"]), _SCALARS),
    st.tuples(
        st.just("loop"),
        _keys(["factory", "observer", "controller", "timebase", "h"]),
        st.one_of(
            st.sampled_from(["paper_loop", "ftcblocks.cli:main", "os:system", "tlo", "ppb"]),
            _SCALARS,
        ),
    ),
    st.tuples(
        st.just("dispersions"),
        _keys(["fault.onset", "fault.bias", "fault.bias[0]", "x0[0]", "plant.J[0, 1]"]),
        st.one_of(
            st.fixed_dictionaries(
                {"dist": st.sampled_from(["uniform", "normal", "choice", "gauss"])},
                optional={"low": _NUMBERS, "high": _NUMBERS, "mean": _NUMBERS, "std": _NUMBERS},
            ),
            _SCALARS,
        ),
    ),
    st.tuples(st.just("params"), _keys(["fault.bias", "fault.bias[1]", "x0[2]"]), _VALUES),
    st.tuples(st.just("grid"), _keys(["fault.effectiveness[3]", "g"]), _VALUES),
    st.tuples(st.just("retention"), _keys(["mode", "decimate", "worst_k", "signals"]), _SCALARS),
    st.tuples(st.just("metrics"), _keys(["tracking_tol", "observer_rho", "rmse_windows"]), _VALUES),
    st.tuples(st.text(_CHARS, min_size=1, max_size=5), st.text(_CHARS, max_size=5), _SCALARS),
)


@fuzz(30)
@given(mutations=st.lists(_MUTATIONS, min_size=1, max_size=2))
def test_campaign_files_never_end_in_a_traceback(mutations):
    doc = json.loads(json.dumps(_CAMPAIGN))
    for section, key, value in mutations:
        table = doc.setdefault(section, {})
        if isinstance(table, dict):
            table[key] = value
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "c.toml"
        path.write_text(_toml(doc), encoding="utf-8")
        _check(*_cli(["campaign", str(path), "--no-worst", "--out", str(Path(tmp) / "o")]))


def test_the_writer_round_trips():
    """The TOML writer above is right (else the fuzz tests would test the writer)."""
    from ftcblocks._toml import tomllib

    doc = {
        "a": 1.5,
        "s": 'x"y\\z\x01\x7f\U0001f600',
        "t": {"v": [1, 2.0, math.inf], "k\n": True},
        "arr": [{"name": "n"}],
    }
    back = tomllib.loads(_toml(doc))
    assert back == doc


@pytest.mark.parametrize("text", ["inf", "nan", "-1", "1e400"])
def test_non_finite_set_values_are_handled(tmp_path, text):
    # A regression guard next to the property: these exact values, every time.
    _check(*_cli(["simulate", "--t-final", "0.003", "--engine", "fast",
                  "--set", f"fault.onset={text}", "--out", str(tmp_path / "o")]))  # fmt: skip
