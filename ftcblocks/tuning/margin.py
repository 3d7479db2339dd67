"""The margin constraint of a tuning study: the sampled loop's multiloop disk margin.

A candidate's loop is made time-invariant (the reference and disturbance frozen at t = 0,
the performance function at φ∞, the campaign's fixed faults kept), with the boundary layer
tanh(z₂/ε) in place of sgn (sgn has no linearization), trimmed, opened at the thrusters
(the commanded thrust ``u`` cut at the fault; the observer keeps reading ``u``) and its
multiloop disk margin computed on the sampled-data loop as simulated (discrete time, the
observer's delay exactly z⁻ᴺ, zero-order hold), on a logarithmic grid up to Nyquist.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["design_margin", "MARGIN_FACTORIES"]

#: Loop factories whose loops the margin constraint knows how to make time-invariant.
MARGIN_FACTORIES = ("paper_loop",)


def _factory_name(factory) -> str:
    name = factory if isinstance(factory, str) else getattr(factory, "__name__", "")
    return name.rsplit(":", 1)[-1].rsplit(".", 1)[-1]


def design_margin(
    factory,
    factory_kwargs: Mapping,
    params: Mapping[str, np.ndarray],
    *,
    n_freq: int = 300,
) -> dict:
    """Multiloop disk margin of the sampled loop of one candidate.

    Parameters
    ----------
    factory : str or callable
        The campaign's loop factory (one of :data:`MARGIN_FACTORIES`).
    factory_kwargs : mapping
        Its keyword arguments for the tuned variant (scenario, observer, controller, h...).
    params : mapping
        Loop parameter values (the campaign's fixed ones and the candidate's), full keys.
    n_freq : int, optional
        Points of the frequency grid.

    Returns
    -------
    dict
        :func:`~ftcblocks.linear.margins.multiloop_disk_margin`'s result.
    """
    from ..linear.margins import multiloop_disk_margin, sampled_frequency_grid
    from ..linear.openings import loop_transfers
    from ..linear.trim import trim_loop
    from ..studies.paper_linear import steady_loop

    name = _factory_name(factory)
    if name not in MARGIN_FACTORIES:
        raise ValueError(
            f"the margin constraint knows the loops of {list(MARGIN_FACTORIES)}, not "
            f"{name!r}; leave min_disk_margin out for this campaign"
        )
    kw = dict(factory_kwargs)
    h = float(kw.get("h", 1e-3))
    allowed = {"scenario", "observer", "controller", "epsilon", "h", "timebase"}
    unknown = sorted(set(kw) - allowed)
    if unknown:
        raise ValueError(
            f"the margin constraint cannot build a steady loop with {unknown}; it takes "
            f"{sorted(allowed)}"
        )
    if kw.get("timebase", "sampled") != "sampled":
        raise ValueError("the margin constraint is the sampled loop's: use timebase = 'sampled'")
    loop = steady_loop(
        kw.get("scenario", "paper"),
        observer=kw.get("observer", "ilo"),
        controller=kw.get("controller", "ppb"),
        epsilon=kw.get("epsilon"),
        timebase="sampled",
        h=h,
    )
    for key, value in params.items():
        if key not in loop.params:
            raise ValueError(f"{key!r} is not a parameter of the steady loop")
        loop.params[key] = np.array(value, dtype=float)
    point = trim_loop(loop)
    transfers = loop_transfers(loop, "u", point, to="fault")
    return multiloop_disk_margin(transfers, sampled_frequency_grid(h, n=n_freq))
