"""The campaign TOML schema of ftcblocks.campaigns.config: what it accepts and refuses."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ftcblocks._toml import tomllib
from ftcblocks.campaigns import load_campaign
from ftcblocks.campaigns.config import campaign_from_dict
from ftcblocks.campaigns.dispersions import Choice, TruncatedNormal
from ftcblocks.campaigns.spec import resolve_factory

PAPER = Path(__file__).resolve().parents[1] / "analysis" / "campaigns" / "paper_faults.toml"

GOOD = """
[campaign]
runs = 4
seed = 5
t_final = 1.0

[loop]
scenario = "paper"

[[variants]]
name = "ilo"
observer = "ilo"

[params]
"fault.onset" = [0, 0, 0, 0]

[dispersions]
"fault.bias[0]" = { dist = "truncated_normal", mean = 2.0, std = 0.5, low = 0.0 }
"fault.ramp" = { dist = "choice", values = [0.0, 1.0] }

[grid]
"fault.effectiveness[3]" = [0.3, 0.7]
"""


def _doc(extra: str = "", base: str = GOOD) -> dict:
    return tomllib.loads(base + extra)


def test_good_file_builds_a_checked_campaign():
    camp = campaign_from_dict(_doc())
    assert camp.runs == 4 and camp.t_final == 1.0 and camp.dispersions.seed == 5
    assert [v.name for v in camp.variants] == ["ilo"]
    _, dist = camp.dispersions.random["fault.bias[0]"]
    assert isinstance(dist, TruncatedNormal) and dist.high == np.inf
    assert isinstance(camp.dispersions.random["fault.ramp"][1], Choice)
    loop = camp.build_loop(camp.variants[0])
    base = camp.base_params(loop)
    np.testing.assert_array_equal(base["fault.onset"], np.zeros(4))


def test_paper_campaign_file_loads():
    camp = load_campaign(PAPER)
    assert [v.name for v in camp.variants] == ["ILO-PPB", "TLO-PPB", "ILO-noPPB", "TLO-noPPB"]
    assert camp.dispersions.grid.n_cells == 50
    assert 10000 % camp.dispersions.grid.n_cells == 0
    for v in camp.variants:
        camp.base_params(camp.build_loop(v))
    # The grid spans both readings of the paper's fault numbers.
    (keys23, v23), (keys4, v4) = camp.dispersions.grid.axes.values()
    assert 0.0 in v23 and 1.0 in v23 and 0.3 in v4 and 0.7 in v4


@pytest.mark.parametrize(
    "extra, match",
    [
        ("[bogus]\nx = 1\n", r"unknown key\(s\) \['bogus'\] in the campaign file.*allowed"),
        ("[metrics]\nrmse = 1\n", r"unknown key\(s\) \['rmse'\] in \[metrics\]; allowed"),
        ('[retention]\nmode = "all"\n', r"mode 'all' is not known; allowed"),
        ("[retention]\nkeep = 1\n", r"unknown key\(s\) \['keep'\] in \[retention\]"),
    ],
)
def test_unknown_sections_and_keys(extra, match):
    with pytest.raises(ValueError, match=match):
        campaign_from_dict(_doc(extra))


def test_unknown_campaign_key():
    doc = _doc()
    doc["campaign"]["nruns"] = 3
    with pytest.raises(ValueError, match=r"\['nruns'\] in \[campaign\]; allowed: \[.*'runs'"):
        campaign_from_dict(doc)


@pytest.mark.parametrize(
    "spec, match",
    [
        ('{ dist = "gauss", mean = 0 }', r"unknown distribution 'gauss'; allowed: \['choice'"),
        ("{ mean = 0 }", r"unknown distribution None"),
        ('{ dist = "normal", mean = 0 }', r"needs \['std'\]"),
        ('{ dist = "uniform", low = 0, high = 1, mode = 2 }', r"\['mode'\] in .*allowed"),
        ('{ dist = "uniform", low = 1, high = 0 }', "low must be < high"),
        ("0.5", "must be a table"),
    ],
)
def test_bad_distribution(spec, match):
    with pytest.raises(ValueError, match=match):
        campaign_from_dict(
            _doc(
                f'"fault.bias[1]" = {spec}\n',
                base=GOOD.replace("[grid]", "[grid_]").split("[grid_]")[0],
            )
        )


def test_unknown_parameter_key_is_named_with_the_known_ones():
    doc = _doc()
    doc["dispersions"]["fault.strength"] = {"dist": "uniform", "low": 0, "high": 1}
    camp = campaign_from_dict(doc)
    with pytest.raises(ValueError, match=r"'fault.strength' is not a parameter.*fault.bias"):
        camp.base_params(camp.build_loop(camp.variants[0]))


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d["campaign"].update(runs=3), "not a multiple of the grid's 2 cells"),
        (lambda d: d["campaign"].update(seed=-1), "seed must be an integer >= 0"),
        (lambda d: d["campaign"].update(t_final=0), "t_final must be a number > 0"),
        (
            lambda d: d["loop"].update(factory="os.path"),
            "unknown loop builder 'os.path'.*paper_loop",
        ),
        (lambda d: d["grid"].update(g={"keys": ["fault.bias[0]"]}), "needs both"),
        (lambda d: d["grid"].update(g=["a"]), "non-empty list of numbers"),
        (lambda d: d["variants"].append({"observer": "tlo"}), "needs a name"),
        (lambda d: d["variants"].append({"name": "ilo"}), "distinct"),
    ],
)
def test_bad_values(mutate, match):
    doc = _doc()
    mutate(doc)
    with pytest.raises(ValueError, match=match):
        campaign_from_dict(doc)


@pytest.mark.parametrize("name", ["os:system", "ftcblocks.cli:main", "ftcblocks.paper:PLANTS", "x"])
def test_a_name_that_is_not_a_registered_builder_is_refused(name):
    """A file's factory only selects a registered builder: nothing else is imported or run."""
    with pytest.raises(
        ValueError, match=r"unknown loop builder .*registered builder: .*paper_loop"
    ):
        resolve_factory(name)


@pytest.mark.parametrize(
    "name", ["paper_loop", "ftcblocks.paper:paper_loop", "ftcblocks.loop:paper_loop"]
)
def test_the_registered_name_and_its_old_spellings_select_paper_loop(name):
    from ftcblocks.paper import paper_loop

    assert resolve_factory(name) is paper_loop


def test_a_file_naming_the_cli_is_refused_when_read():
    """Before: factory = "ftcblocks.cli:main" with argv = [...] ran a CLI command."""
    doc = _doc()
    doc["loop"] = {"factory": "ftcblocks.cli:main", "argv": ["simulate", "--out", "x"]}
    with pytest.raises(
        ValueError, match=r"\[loop\] factory: unknown loop builder 'ftcblocks.cli:main'"
    ):
        campaign_from_dict(doc)


def test_the_old_spelling_keeps_the_fingerprint_of_a_folder_written_with_it():
    old = campaign_from_dict({**_doc(), "loop": {"factory": "ftcblocks.paper:paper_loop"}})
    new = campaign_from_dict({**_doc(), "loop": {"factory": "paper_loop"}})
    assert old.fingerprint() == new.fingerprint()
    assert old.describe()["factory"] == "paper_loop"
    assert len(new.accepted_fingerprints()) == 3  # the name and its two old spellings


def test_file_errors(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_campaign(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[campaign\nruns = 1")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_campaign(bad)


def test_tied_dispersion_and_initial_state_keys():
    doc = _doc()
    doc["dispersions"]["misalign"] = tomllib.loads(
        'x = { keys = ["fault.onset[0]", "fault.onset[3]"], dist = "uniform", low = 0, high = 1 }'
    )["x"]
    doc["dispersions"]["x0[0]"] = {"dist": "uniform", "low": 0.4, "high": 0.6}
    camp = campaign_from_dict(doc)
    keys, _ = camp.dispersions.random["misalign"]
    assert [k.text for k in keys] == ["fault.onset[0]", "fault.onset[3]"]
    base = camp.base_params(camp.build_loop(camp.variants[0]))
    d = camp.dispersions.draw(0, base)
    assert float(d["fault.onset[0]"]) == float(d["fault.onset[3]"])
    assert base["x0"].shape == (camp.build_loop(camp.variants[0]).nstates,)
    doc["dispersions"]["bad"] = {"keys": "plant.J", "dist": "normal", "mean": 0, "std": 1}
    with pytest.raises(ValueError, match="keys must be a non-empty list"):
        campaign_from_dict(doc)
