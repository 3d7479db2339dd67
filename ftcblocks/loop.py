"""Loop assembly: a closed loop is blocks plus signal names.

Blocks connect by signal name (python-control's implicit interconnection).  The paper's
loop has seven roles (:data:`ROLES`)::

    reference ─ yd, yd_dot, yd_ddot ─┬─────────────► controller ─ u ─┬─► fault ─ ua ─► plant
    disturbance ─ d ─────────────────┼──► fault, plant               └─► observer
    plant ─ chi1, chi2 ──────────────┴──► controller, observer, monitor
    observer ─ dhat ─► controller;   fault ─ d_l (true lumped disturbance, for judging d̂)
    monitor ─ e, bound, bound_lo, bound_hi (tracking error and the prescribed band)

The assembly is open: any block can be replaced by another with the same signals
(:meth:`Loop.replace`), any number of extra blocks can be added under roles of their own
(:meth:`Loop.add`), and a block can be inserted on a named signal for chosen readers only
(:meth:`Loop.insert`: a delay between the controller's ``u`` and the fault while the observer
keeps reading the commanded ``u``).  The result is a :class:`Loop`, a
:class:`control.InterconnectedSystem` whose typed :class:`LoopInfo` (``loop.info``) records
its blocks by role and how they were wired, so every engine and linear tool takes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .observers import observer_initial_state
from .performance import PerformanceFunction
from .scenarios import Scenario

__all__ = [
    "ROLES",
    "LOOP_OUTPUTS",
    "Insertion",
    "LoopInfo",
    "Loop",
    "closed_loop",
    "loop_roles",
    "loop_initial_state",
]

#: The roles of the paper's loop, in the order of the loop's state vector.
ROLES = ("plant", "fault", "observer", "controller", "reference", "disturbance", "monitor")

#: Signals every paper loop outputs, by base name (length 3 unless thrust: m).  A loop with
#: extra or inserted blocks outputs these (those present) and then the extra blocks' outputs.
LOOP_OUTPUTS = (
    "chi1",
    "chi2",
    "e",
    "bound",
    "bound_lo",
    "bound_hi",
    "u",
    "ua",
    "dhat",
    "d_l",
    "chi2hat",
    "yd",
    "d",
)


def _base(label: str) -> str:
    return label.split("[")[0]


@dataclass(frozen=True)
class Insertion:
    """A block inserted on a named signal.

    Parameters
    ----------
    block : InputOutputSystem
        The block; it gets one input per element of ``signal`` and as many outputs.  Its
        inputs are renamed ``signal[i]`` and its outputs ``output[i]``.
    signal : str
        Base name of the signal it reads (``'u'``, ``'chi2'``...).
    to : str or tuple of str, optional
        Roles that read the block's output instead of ``signal`` (default: every block that
        reads ``signal``).  The others keep reading ``signal``.
    output : str, optional
        Base name of its output signal (default ``signal + '_' + role``).
    role : str, optional
        Its role in the loop (default the block's name).
    """

    block: object
    signal: str
    to: str | tuple | None = None
    output: str | None = None
    role: str | None = None


@dataclass
class LoopInfo:
    """What a :class:`Loop` knows about itself.

    Parameters
    ----------
    blocks : dict
        Role → block as wired in the loop (the objects in ``loop.syslist``, in that order):
        a block whose inputs were renamed by an insertion is a renamed copy.
    timebase : str
        ``'sampled'`` or ``'continuous'``.
    dt : float
        python-control ``dt`` (0 continuous, h sampled).
    performance : PerformanceFunction or None
        The bound the monitor reports.
    x0 : ndarray or None
        Default initial state of the whole loop.
    enforces_bound : bool
        Whether the controller needs the error inside the bound (PPB).
    scenario : Scenario or None
        Scenario the loop was built from.
    labels : dict or None
        Human-readable names of the variants used (observer, controller, plant...).
    given : dict
        Role → block as given, before any renaming (what :meth:`Loop.replace` rebuilds from).
    insertions : tuple of Insertion
        The insertions, resolved (role, output and readers filled in), in order.
    name : str
        Name of the loop.
    """

    blocks: dict
    timebase: str
    dt: float
    performance: PerformanceFunction | None
    x0: np.ndarray | None = None
    enforces_bound: bool = False
    scenario: Scenario | None = None
    labels: dict | None = None
    given: dict = field(default_factory=dict)
    insertions: tuple = ()
    name: str = "closed_loop"

    @property
    def roles(self) -> tuple[str, ...]:
        """The roles, in the order of the loop's state vector."""
        return tuple(self.blocks)


class Loop(ct.InterconnectedSystem):
    """An assembled closed loop: a python-control diagram with its typed metadata.

    Made by :func:`closed_loop` / :func:`paper_loop` (not constructed directly).  It is an
    :class:`control.InterconnectedSystem` in every respect (simulate, linearize, copy), plus
    ``info`` (:class:`LoopInfo`) and the methods that build variants of it.
    """

    info: LoopInfo

    @classmethod
    def _wrap(cls, sys: ct.InterconnectedSystem, info: LoopInfo) -> Loop:
        # python-control builds the diagram (interconnect resolves the signal names); the
        # Loop takes its state over rather than repeating that resolution.
        loop = cls.__new__(cls)
        loop.__dict__.update(sys.__dict__)
        loop.info = info
        return loop

    @property
    def ftc(self) -> LoopInfo:
        """Alias of :attr:`info` (the name the engines and the linear tools read)."""
        return self.info

    def state_slices(self) -> dict[str, slice]:
        """Role → slice of the loop's state vector."""
        out = {}
        for role, sys in loop_roles(self):
            start = self.state_offset[self.syslist.index(sys)]
            out[role] = slice(start, start + sys.nstates)
        return out

    def signals(self) -> dict[str, dict]:
        """Signal table: base name → ``{'source': role, 'destinations': [roles], 'size': n}``."""
        table: dict[str, dict] = {}
        pairs = loop_roles(self)
        for role, sys in pairs:
            for lab in sys.output_labels:
                entry = table.setdefault(
                    _base(lab), {"source": role, "destinations": [], "size": 0}
                )
                entry["size"] += 1
        for role, sys in pairs:
            for base in dict.fromkeys(_base(lab) for lab in sys.input_labels):
                if base in table and role not in table[base]["destinations"]:
                    table[base]["destinations"].append(role)
        return table

    def _rebuild(self, given: dict, insertions: Sequence[Insertion]) -> Loop:
        info = self.info
        new = closed_loop(
            insertions=insertions,
            performance=info.performance,
            enforces_bound=info.enforces_bound,
            name=info.name,
            scenario=info.scenario,
            labels=info.labels,
            **given,
        )
        if info.x0 is not None:
            new.info.x0 = _carry_state(self, new)
        return new

    def replace(self, **blocks) -> Loop:
        """The same loop with blocks replaced by role (inserted blocks included).

        Parameters
        ----------
        **blocks
            Role → new block with the same signals (``plant=my_plant``).
        """
        known = set(self.info.given) | {ins.role for ins in self.info.insertions}
        unknown = sorted(set(blocks) - known)
        if unknown:
            raise ValueError(
                f"no block with role(s) {unknown} in this loop; its roles are {sorted(known)}"
                " (use add() for a new role)"
            )
        given = {r: blocks.get(r, b) for r, b in self.info.given.items()}
        insertions = [
            replace(ins, block=blocks[ins.role]) if ins.role in blocks else ins
            for ins in self.info.insertions
        ]
        return self._rebuild(given, insertions)

    def add(self, role: str, block) -> Loop:
        """The loop with an extra block, connected by its signal names.

        Parameters
        ----------
        role : str
            Its role (a new one).
        block : InputOutputSystem
            The block; its inputs read the loop's signals of the same names, and its outputs
            become loop outputs (and feed any block that reads them).
        """
        if role in self.info.blocks:
            raise ValueError(f"role {role!r} is taken; use replace() to swap that block")
        given = {**self.info.given, role: block}
        return self._rebuild(given, self.info.insertions)

    def insert(
        self,
        block,
        signal: str,
        *,
        to: str | Sequence[str] | None = None,
        output: str | None = None,
        role: str | None = None,
    ) -> Loop:
        """The loop with ``block`` inserted on ``signal`` for the readers ``to``.

        Parameters
        ----------
        block : InputOutputSystem
            As many inputs and outputs as ``signal`` has elements.
        signal : str
            Base name of the signal (``'u'``, ``'ua'``, ``'chi2'``...).
        to : str or sequence of str, optional
            Roles that read the inserted block's output (default: every reader of
            ``signal``); e.g. ``to='fault'`` delays the thrust the fault sees while the
            observer keeps the commanded one.
        output : str, optional
            Base name of the block's output (default ``signal + '_' + role``).
        role : str, optional
            Role of the block (default its name).

        Returns
        -------
        Loop
            A new loop; the initial state keeps every existing block's part, the new block
            starts at zero.
        """
        ins = Insertion(block, signal, to=to, output=output, role=role)
        return self._rebuild(self.info.given, (*self.info.insertions, ins))


def loop_roles(loop: ct.InterconnectedSystem) -> list[tuple[str, ct.InputOutputSystem]]:
    """(role, block) pairs of an assembled loop, in the order of its state vector.

    Parameters
    ----------
    loop : Loop
        A loop from :func:`closed_loop` / :func:`paper_loop`.

    Raises
    ------
    ValueError
        If the loop carries no block table, or a block of the diagram is not in it.
    """
    info = getattr(loop, "ftc", None)
    if not isinstance(info, LoopInfo):
        raise ValueError(
            "loop has no block table (a Loop's info): build it with "
            "ftcblocks.loop.closed_loop or paper_loop"
        )
    by_id = {id(sys): role for role, sys in info.blocks.items()}
    pairs = []
    for sys in loop.syslist:
        if id(sys) not in by_id:
            raise ValueError(f"block {sys.name!r} of the loop is not in its block table")
        pairs.append((by_id[id(sys)], sys))
    return pairs


def _carry_state(old: Loop, new: Loop) -> np.ndarray:
    """The new loop's initial state: each role's part from the old loop where it fits."""
    old_x0, old_sl = old.info.x0, old.state_slices()
    parts = []
    for role, sys in loop_roles(new):
        sl = old_sl.get(role)
        if sl is not None and sl.stop - sl.start == sys.nstates:
            parts.append(old_x0[sl])
        else:
            parts.append(np.zeros(sys.nstates))
    return np.concatenate(parts) if parts else np.zeros(0)


def _check_role(role) -> str:
    if not isinstance(role, str) or not role.isidentifier():
        raise ValueError(f"a role must be a name like 'plant' or 'delay'; got {role!r}")
    return role


def _as_tuple(value) -> tuple | None:
    if value is None:
        return None
    return (value,) if isinstance(value, str) else tuple(value)


def _wire(given: dict, insertions: Sequence[Insertion]):
    """Resolve the insertions: each role's input and output labels, and the resolved list."""
    inputs = {role: list(sys.input_labels) for role, sys in given.items()}
    outputs = {role: list(sys.output_labels) for role, sys in given.items()}
    blocks = dict(given)
    resolved = []
    for ins in insertions:
        if not isinstance(ins, Insertion):
            raise ValueError(f"insertions must be Insertion objects; got {type(ins).__name__}")
        sys = ins.block
        role = _check_role(ins.role or sys.name)
        if role in blocks:
            raise ValueError(
                f"role {role!r} is taken in this loop; give the inserted block another "
                f"role= (roles now: {list(blocks)})"
            )
        produced = {_base(lab): r for r, labs in outputs.items() for lab in labs}
        if ins.signal not in produced:
            raise ValueError(
                f"cannot insert {role!r} on {ins.signal!r}: no block of the loop outputs it. "
                f"Signals of the loop: {sorted(produced)}"
            )
        names = [lab for lab in outputs[produced[ins.signal]] if _base(lab) == ins.signal]
        readers = [r for r, labs in inputs.items() if any(_base(lab) == ins.signal for lab in labs)]
        to = _as_tuple(ins.to)
        if to is None:
            to = tuple(readers)
        bad = [r for r in to if r not in readers]
        if bad or not to:
            raise ValueError(
                f"signal {ins.signal!r} is read by {readers}; cannot route the inserted "
                f"block to {bad or list(to)}. Give to= one or more of {readers} (or None for all)"
            )
        n = len(names)
        if sys.ninputs != n or sys.noutputs != n:
            raise ValueError(
                f"the block inserted on {ins.signal!r} needs {n} inputs and {n} outputs "
                f"(one per element); {sys.name!r} has {sys.ninputs} and {sys.noutputs}"
            )
        out = ins.output or f"{ins.signal}_{role}"
        out_names = [lab.replace(ins.signal, out, 1) for lab in names]
        if out in produced:
            raise ValueError(f"signal {out!r} already exists in the loop; give another output=")
        rename = dict(zip(names, out_names, strict=True))
        for r in to:
            inputs[r] = [rename.get(lab, lab) for lab in inputs[r]]
        inputs[role], outputs[role], blocks[role] = list(names), out_names, sys
        resolved.append(Insertion(sys, ins.signal, to=to, output=out, role=role))
    wired = {}
    for role, sys in blocks.items():
        if list(sys.input_labels) == inputs[role] and list(sys.output_labels) == outputs[role]:
            wired[role] = sys
        else:
            new = sys.copy(name=sys.name)
            new.update_names(inputs=inputs[role], outputs=outputs[role])
            wired[role] = new
    return wired, tuple(resolved)


def closed_loop(
    *,
    performance: PerformanceFunction | None = None,
    insertions: Sequence[Insertion] = (),
    enforces_bound: bool = False,
    name: str = "closed_loop",
    x0: ArrayLike | None = None,
    scenario: Scenario | None = None,
    labels: dict | None = None,
    **blocks,
) -> Loop:
    """Interconnect blocks by signal name into a :class:`Loop`.

    Parameters
    ----------
    performance : PerformanceFunction, optional
        The bound the monitor reports (for the loop's metadata and the linear tools).
    insertions : sequence of Insertion, optional
        Blocks inserted on named signals, applied in order (a later one can sit on an
        earlier one's output).
    enforces_bound : bool, optional
        True when the controller is a PPB law.
    name : str, optional
        Name of the interconnected system.
    x0 : array_like, optional
        Default initial state of the loop.
    scenario : Scenario, optional
        Scenario the blocks were built from.
    labels : dict, optional
        Names of the variants used.
    **blocks
        Role → block, e.g. the seven of :data:`ROLES` and any extra ones; all in one
        timebase (python-control cannot mix them; static blocks with ``dt=None`` adopt it).

    Returns
    -------
    Loop
        No external inputs; outputs :data:`LOOP_OUTPUTS` (those some block produces), then
        every output of the blocks outside :data:`ROLES`.
    """
    if not blocks:
        raise ValueError(f"a loop needs blocks, given by role ({', '.join(ROLES)}, ...)")
    for role in blocks:
        _check_role(role)
    wired, resolved = _wire(blocks, insertions)
    dts = {role: sys.dt for role, sys in wired.items()}
    distinct = {dt for dt in dts.values() if dt is not None}
    if len(distinct) > 1:
        raise ValueError(
            f"all blocks must share one timebase (python-control cannot mix "
            f"continuous and discrete blocks); got dt by role {dts}"
        )
    dt = distinct.pop() if distinct else 0
    _check_shared_defaults(wired)
    produced = {}
    for sys in wired.values():
        for lab in sys.output_labels:
            produced.setdefault(_base(lab), []).append(lab)
    outputs = [lab for base in LOOP_OUTPUTS for lab in produced.get(base, [])]
    for role, sys in wired.items():
        if role not in ROLES:
            outputs += [lab for lab in sys.output_labels if lab not in outputs]
    sys = ct.interconnect(
        list(wired.values()), inputs=[], outputs=outputs, name=name, dt=dt, check_unused=False
    )
    info = LoopInfo(
        blocks=wired,
        timebase="continuous" if dt == 0 else "sampled",
        dt=dt,
        performance=performance,
        x0=None if x0 is None else np.asarray(x0, dtype=float),
        enforces_bound=enforces_bound,
        scenario=scenario,
        labels=labels,
        given=dict(blocks),
        insertions=resolved,
        name=name,
    )
    return Loop._wrap(sys, info)


def _check_shared_defaults(blocks: dict) -> None:
    """Raise if two blocks give one parameter key different defaults.

    python-control merges the blocks' defaults into one dict, the last block winning: a
    controller and a monitor built from different bounds (``performance.*``) would silently
    run with one of them.
    """
    seen: dict = {}
    for role, sys in blocks.items():
        for key, value in getattr(sys, "params", {}).items():
            if key not in seen:
                seen[key] = (role, value)
                continue
            first, val0 = seen[key]
            a, b = np.asarray(val0), np.asarray(value)
            if a.shape != b.shape or not np.array_equal(a, b):
                raise ValueError(
                    f"blocks {first!r} and {role!r} give parameter {key!r} different defaults "
                    f"({val0!r} vs {value!r}); build them from the same values"
                )


def loop_initial_state(loop: Loop, chi1_0: ArrayLike, chi2_0: ArrayLike) -> np.ndarray:
    """Initial state of a loop: plant at (χ₁(0), χ₂(0)), observer χ̂₂(0) = χ₂(0), others 0.

    Parameters
    ----------
    loop : Loop
        A loop made by :func:`closed_loop`.
    chi1_0, chi2_0 : array_like, shape (3,)
        Initial attitude [rad] and rates [rad/s].
    """
    parts = []
    for role, sys in loop_roles(loop):
        if role == "plant":
            parts.append(np.concatenate([np.asarray(chi1_0, float), np.asarray(chi2_0, float)]))
        elif role == "observer":
            parts.append(observer_initial_state(sys, chi2_0))
        else:
            parts.append(np.zeros(sys.nstates))
    return np.concatenate(parts) if parts else np.zeros(0)


_MOVED = ("paper_loop", "PLANTS", "OBSERVERS", "CONTROLLERS")


def __getattr__(name: str):
    # The paper's factory lives in ftcblocks.paper; the old import path keeps working for
    # one release with a warning.
    if name in _MOVED:
        import warnings

        from . import paper

        warnings.warn(
            f"ftcblocks.loop.{name} moved to ftcblocks.paper.{name}; import it from there "
            "(or from ftcblocks)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(paper, name)
    raise AttributeError(f"module 'ftcblocks.loop' has no attribute {name!r}")
