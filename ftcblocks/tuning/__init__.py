"""Tuning a design against campaign statistics: Optuna studies on common random numbers.

A study (:class:`~ftcblocks.tuning.config.TuningConfig`, read from TOML by
:func:`~ftcblocks.tuning.config.load_tuning`) searches loop parameter keys
(:mod:`~ftcblocks.tuning.space`) to maximise the lower confidence bound of P(held |
controllable) of a campaign, then to minimise thrust (:mod:`~ftcblocks.tuning.objective`),
subject to a margin constraint (:mod:`~ftcblocks.tuning.margin`); candidates race on
growing run counts and the winner is checked on a held-out seed
(:func:`~ftcblocks.tuning.run.run_tuning`).
"""

from .config import Constraints, Racing, TuningConfig, load_tuning, tuning_from_dict
from .objective import Objective, bound_step, lower_bound, table_statistics
from .run import run_tuning
from .space import Dimension, SearchSpace, space_from_dict
from .study import best_trial, candidate_id, study_trials

__all__ = [
    "TuningConfig",
    "Racing",
    "Constraints",
    "load_tuning",
    "tuning_from_dict",
    "Objective",
    "lower_bound",
    "bound_step",
    "table_statistics",
    "Dimension",
    "SearchSpace",
    "space_from_dict",
    "run_tuning",
    "study_trials",
    "best_trial",
    "candidate_id",
]
