"""A tuning study from a TOML file (parsed with :mod:`tomllib`, never evaluated).

Schema (documented in the docs, *Tuning*)::

    [tuning]       name, variant (the campaign variant tuned; default the first),
                   sampler = "tpe" | "cmaes", trials, sampler_seed
    [campaign]     file = "../campaigns/paper_faults.toml" (relative to this file), or the
                   campaign itself inline: [campaign.campaign], [campaign.loop],
                   [[campaign.variants]], [campaign.dispersions] ... (the campaign schema)
    [space]        "key" = { low, high, log = false, integer = false }
    [objective]    confidence = 0.95, interval = "wilson" | "clopper-pearson",
                   thrust = "peak" | "energy", thrust_quantile = 0.95, thrust_scale = 100
    [racing]       first = 50, factor = 2, runs = 200 (rungs first, first·factor, ... runs)
    [constraints]  min_disk_margin = 0.3 (omit: none), max_thrust = 1e3 (omit: none),
                   n_freq = 300
    [validation]   seed (default: the tuning seed + 1), runs (default: the last rung)

Every key is checked: an unknown one is refused with what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

from .._toml import read_toml
from ..campaigns import Campaign, campaign_from_dict, load_campaign
from .objective import Objective
from .space import SearchSpace, space_from_dict

__all__ = ["SAMPLERS", "Racing", "Constraints", "TuningConfig", "load_tuning", "tuning_from_dict"]

#: Optuna samplers a study may use.
SAMPLERS = ("tpe", "cmaes")

_SECTIONS = {
    "tuning": ("name", "variant", "sampler", "trials", "sampler_seed"),
    "campaign": None,
    "space": None,
    "objective": ("confidence", "interval", "thrust", "thrust_quantile", "thrust_scale"),
    "racing": ("first", "factor", "runs"),
    "constraints": ("min_disk_margin", "max_thrust", "n_freq"),
    "validation": ("seed", "runs"),
}


def _check_keys(table: Mapping, allowed, where: str) -> None:
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def _whole(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name} must be a whole number >= {minimum}; got {value!r}")
    return value


@dataclass(frozen=True)
class Racing:
    """Growing run counts at which a candidate is judged (successive halving).

    Parameters
    ----------
    first : int
        Runs of the first rung.
    factor : int
        Growth factor between rungs (and Optuna's reduction factor: at each rung the best
        1/factor of the candidates go on).
    runs : int
        Runs of the last rung (the full evaluation); the rungs are first·factorᵏ below it,
        then ``runs``.
    """

    first: int = 50
    factor: int = 2
    runs: int = 200

    def __post_init__(self):
        _whole(self.first, "[racing] first", 1)
        _whole(self.factor, "[racing] factor", 2)
        _whole(self.runs, "[racing] runs", 1)
        if self.first > self.runs:
            raise ValueError(
                f"[racing] first ({self.first}) must not exceed runs ({self.runs})"
            )

    @property
    def rungs(self) -> list[int]:
        """Run counts of the rungs, increasing, the last one ``runs``."""
        out, r = [], self.first
        while r < self.runs:
            out.append(r)
            r *= self.factor
        return [*out, self.runs]


@dataclass(frozen=True)
class Constraints:
    """What a candidate must satisfy to be feasible.

    Parameters
    ----------
    min_disk_margin : float or None
        Lowest multiloop disk margin of the sampled loop (None: not checked).
    max_thrust : float or None
        Highest value of the thrust measure (None: not checked).
    n_freq : int
        Frequency points of the margin computation.
    """

    min_disk_margin: float | None = None
    max_thrust: float | None = None
    n_freq: int = 300

    def __post_init__(self):
        for name in ("min_disk_margin", "max_thrust"):
            v = getattr(self, name)
            if v is not None and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0
                or math.isnan(v)
            ):
                raise ValueError(f"[constraints] {name} must be a number > 0; got {v!r}")
        _whole(self.n_freq, "[constraints] n_freq", 10)


@dataclass(frozen=True)
class TuningConfig:
    """A tuning study: a campaign, the keys to tune, the objective, racing and checks.

    Parameters
    ----------
    campaign : Campaign
        The evaluation campaign (its seed is the tuning seed: every candidate sees the
        same draws, run i the same fault).
    space : SearchSpace
        What is tuned.
    name : str, optional
        Study name.
    variant : str or None, optional
        The campaign variant that is the design (default: the first).
    sampler : {'tpe', 'cmaes'}, optional
        Optuna sampler.
    trials : int, optional
        Trials of the study (finished or pruned).
    sampler_seed : int, optional
        Seed of the sampler.
    objective : Objective, optional
        The score.
    racing : Racing, optional
        Run counts of the rungs.
    constraints : Constraints, optional
        Feasibility.
    validation_seed : int or None, optional
        Seed of the held-out validation (default: the tuning seed + 1).
    validation_runs : int or None, optional
        Runs of the validation (default: the last rung).
    """

    campaign: Campaign
    space: SearchSpace
    name: str = "tuning"
    variant: str | None = None
    sampler: str = "tpe"
    trials: int = 30
    sampler_seed: int = 0
    objective: Objective = field(default_factory=Objective)
    racing: Racing = field(default_factory=Racing)
    constraints: Constraints = field(default_factory=Constraints)
    validation_seed: int | None = None
    validation_runs: int | None = None

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise ValueError(f"[tuning] sampler must be one of {SAMPLERS}; got {self.sampler!r}")
        _whole(self.trials, "[tuning] trials", 1)
        _whole(self.sampler_seed, "[tuning] sampler_seed", 0)
        names = [v.name for v in self.campaign.variants]
        if self.variant is not None and self.variant not in names:
            raise ValueError(f"[tuning] variant {self.variant!r} is not one of {names}")
        if self.validation_seed is not None:
            _whole(self.validation_seed, "[validation] seed", 0)
            if self.validation_seed == self.seed:
                raise ValueError(
                    f"[validation] seed {self.validation_seed} is the tuning seed: the "
                    "held-out check needs draws never used while tuning"
                )
        if self.validation_runs is not None:
            _whole(self.validation_runs, "[validation] runs", 1)
        # Every rung must be a valid campaign size (a grid needs whole multiples of its
        # cells): refuse now rather than at the first rung.
        for r in self.racing.rungs + [self.holdout_runs]:
            self.campaign.with_(runs=r)

    @property
    def seed(self) -> int:
        """The tuning seed: the campaign's (common random numbers for every candidate)."""
        return int(self.campaign.dispersions.seed)

    @property
    def holdout_seed(self) -> int:
        """The held-out seed (never the tuning seed)."""
        return self.seed + 1 if self.validation_seed is None else int(self.validation_seed)

    @property
    def holdout_runs(self) -> int:
        """Runs of the held-out validation."""
        return self.racing.runs if self.validation_runs is None else int(self.validation_runs)

    @property
    def variant_name(self) -> str:
        """The tuned variant's name."""
        return self.variant or self.campaign.variants[0].name

    def design_campaign(self) -> Campaign:
        """The campaign restricted to the tuned variant."""
        v = next(v for v in self.campaign.variants if v.name == self.variant_name)
        return self.campaign.with_(variants=(v,))

    def with_(self, **changes) -> TuningConfig:
        """A copy with fields replaced."""
        return replace(self, **changes)


def tuning_from_dict(doc: Mapping, *, source: str = "<dict>", root: Path | None = None):
    """A :class:`TuningConfig` from a parsed tuning document.

    Parameters
    ----------
    doc : mapping
        As :func:`tomllib.load` returns it.
    source : str, optional
        Where it came from (messages).
    root : Path, optional
        Folder a ``[campaign] file`` is relative to (default: the working directory).
    """
    _check_keys(doc, _SECTIONS, f"the tuning file {source}")
    for name, allowed in _SECTIONS.items():
        if allowed is not None and name in doc:
            if not isinstance(doc[name], Mapping):
                raise ValueError(f"[{name}] must be a table")
            _check_keys(doc[name], allowed, f"[{name}]")
    camp = doc.get("campaign")
    if not isinstance(camp, Mapping) or not camp:
        raise ValueError(
            "[campaign] is missing: give file = \"path/to/campaign.toml\" or the campaign "
            "inline ([campaign.campaign], [campaign.loop], ...)"
        )
    if "file" in camp:
        if set(camp) != {"file"}:
            raise ValueError("[campaign] gives either file = ... or the campaign inline, not both")
        path = Path(camp["file"])
        if not path.is_absolute():
            path = (root or Path.cwd()) / path
        campaign = load_campaign(path)
    else:
        campaign = campaign_from_dict(camp, source=f"{source} [campaign]")
    tun = dict(doc.get("tuning", {}))
    val = dict(doc.get("validation", {}))
    return TuningConfig(
        campaign=campaign,
        space=space_from_dict(doc.get("space", {})),
        name=tun.get("name", "tuning"),
        variant=tun.get("variant"),
        sampler=tun.get("sampler", "tpe"),
        trials=tun.get("trials", 30),
        sampler_seed=tun.get("sampler_seed", 0),
        objective=Objective(**doc.get("objective", {})),
        racing=Racing(**doc.get("racing", {})),
        constraints=Constraints(**doc.get("constraints", {})),
        validation_seed=val.get("seed"),
        validation_runs=val.get("runs"),
    )


def load_tuning(path: str | Path) -> TuningConfig:
    """Read a tuning TOML file.

    Parameters
    ----------
    path : str or Path
        The file.
    """
    path = Path(path)
    doc = read_toml(path, "tuning file")
    return tuning_from_dict(doc, source=str(path), root=path.parent)
