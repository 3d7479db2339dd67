"""Fault campaigns: dispersions of any block parameter, Monte Carlo runs in chunks on the
batched engine (in-process, a process pool or Dask), resumable Parquet results, statistics
and figures.

A campaign is a loop (or a function that builds one) and its variants, the dispersions, a
number of runs, the metrics and the trajectories to keep (:class:`Campaign`); it is built
in code or read from a TOML file (:func:`load_campaign`), run with :func:`run_campaign`,
and summarised by :mod:`~ftcblocks.campaigns.stats` and :mod:`~ftcblocks.campaigns.figures`.
"""

from .config import campaign_from_dict, load_campaign
from .dispersions import (
    DISTRIBUTIONS,
    Choice,
    Dispersions,
    Grid,
    Integers,
    LogUniform,
    Misalignment,
    Normal,
    TruncatedNormal,
    Uniform,
    parse_key,
)
from .runner import read_runs, read_trajectories, rerun, run_campaign, simulate_runs
from .spec import Campaign, MetricOptions, Retention, Variant
from .stats import held_probability

__all__ = [
    "Campaign",
    "Variant",
    "MetricOptions",
    "Retention",
    "Dispersions",
    "Grid",
    "Uniform",
    "Normal",
    "TruncatedNormal",
    "LogUniform",
    "Choice",
    "Integers",
    "Misalignment",
    "held_probability",
    "DISTRIBUTIONS",
    "parse_key",
    "load_campaign",
    "campaign_from_dict",
    "run_campaign",
    "read_runs",
    "read_trajectories",
    "rerun",
    "simulate_runs",
]
