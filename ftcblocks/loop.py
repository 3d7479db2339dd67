"""Loop assembly: a closed loop is blocks plus signal names.

Blocks connect by signal name (python-control's implicit interconnection): every input
reads the output of the same name.  The assembly knows no particular loop — roles are
whatever names the blocks are given under (the paper's seven are in
:mod:`ftcblocks.paper`), the outputs are the ones asked for (default: every block's), a
block that reads another block's parameters (a controller's nominal model reading the
plant's ``plant.J``) is bound to it explicitly (``bindings=``), and each block's initial
state comes from its kernel (:attr:`~ftcblocks.kernels.Kernel.initial_state`) or from the
assembly (``initial=``).

The assembly is open: any block can be replaced by another with the same signals
(:meth:`Loop.replace`), any number of extra blocks can be added under roles of their own
(:meth:`Loop.add`), and a block can be inserted on a named signal for chosen readers only
(:meth:`Loop.insert`: a delay between the controller's ``u`` and the fault while the observer
keeps reading the commanded ``u``).  The result is a :class:`Loop`, a
:class:`control.InterconnectedSystem` whose typed :class:`LoopInfo` (``loop.info``) records
its blocks by role and how they were wired (:class:`Wiring`), so every engine and linear
tool takes it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np
from numpy.typing import ArrayLike

from .blocks.performance import PerformanceFunction
from .kernels import ParamLayout, kernel_of, kernel_system
from .scenarios import Scenario
from .wiring import Wiring, resolve_wiring

__all__ = [
    "EXOGENOUS_ROLES",
    "Insertion",
    "LoopInfo",
    "Loop",
    "closed_loop",
    "loop_roles",
]


#: Source roles a loop can leave out so that their signals become its inputs.
EXOGENOUS_ROLES = ("reference", "disturbance")

def _base(label: str) -> str:
    return label.split("[")[0]


@dataclass(frozen=True)
class Insertion:
    """A block inserted on a named signal.

    Parameters
    ----------
    block : InputOutputSystem
        The block; it gets one input per element of ``signal`` and at least as many
        outputs.  Its inputs are renamed ``signal[i]`` and its first outputs ``output[i]``;
        further outputs (a wheel's momentum) keep their names and are logged.
    signal : str
        Base name of the signal it reads (``'u'``, ``'chi2'``...).
    to : str or tuple of str, optional
        Roles that read the block's output instead of ``signal`` (default: every block that
        reads ``signal``).  The others keep reading ``signal``.
    output : str, optional
        Base name of its output signal (default ``signal + '_' + role``).
    role : str, optional
        Its role in the loop (default the block's name).
    x0 : array_like, optional
        Its initial state (default: its kernel's ``initial_state``, else zero).
    """

    block: object
    signal: str
    to: str | tuple | None = None
    output: str | None = None
    role: str | None = None
    x0: object = None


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
    outputs : tuple of str or None
        Base names the loop outputs first, as given to :func:`closed_loop` (None: every
        block's outputs).
    logged : tuple of str
        Roles all of whose outputs follow (blocks added or inserted later).
    bindings : dict
        Role → {namespace: block name or None}, as given to :func:`closed_loop` (the paper's:
        ``{'controller': {'plant': 'plant'}, ...}``).
    reads : dict
        Role → {key read: key that answers it, or None for the block's own default}: how
        every read of another block's parameter was resolved.
    initial : dict
        Role → initial state (array) or rule (``rule(conditions) -> x0``) given at assembly.
    conditions : dict
        The named initial conditions ``loop.info.x0`` was made from (``chi1``, ``chi2``...).
    wiring : Wiring or None
        The resolved connections: which block output feeds which block input, with the
        offsets of every block's states, inputs and outputs.
    exogenous : tuple of str
        Roles left out of the diagram whose signals are the loop's inputs
        (:mod:`ftcblocks.exogenous`); empty for a closed loop.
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
    outputs: tuple | None = None
    logged: tuple = ()
    bindings: dict = field(default_factory=dict)
    reads: dict = field(default_factory=dict)
    initial: dict = field(default_factory=dict)
    conditions: dict = field(default_factory=dict)
    wiring: Wiring | None = None
    exogenous: tuple = ()

    @property
    def roles(self) -> tuple[str, ...]:
        """The roles, in the order of the loop's state vector."""
        return tuple(self.blocks)


class _DiagramCallback:
    """python-control's diagram callback (``_update_params`` then ``_rhs`` or ``_out``), as
    an object that pickles."""

    def __init__(self, loop, method: str):
        self.loop, self.method = loop, method

    def __call__(self, t, x, u, params):
        self.loop._update_params(params)
        return getattr(self.loop, self.method)(t, x, u)


class Loop(ct.InterconnectedSystem):
    """An assembled closed loop: a python-control diagram with its typed metadata.

    Made by :func:`closed_loop` / :func:`paper_loop` (not constructed directly).  It is an
    :class:`control.InterconnectedSystem` in every respect (simulate, linearize, copy), plus
    ``info`` (:class:`LoopInfo`) and the methods that build variants of it.
    """

    info: LoopInfo

    @classmethod
    def _build(cls, info: LoopInfo, *, inputs: Sequence[str], outputs: Sequence[str],
               name: str | None, dt) -> Loop:  # fmt: skip
        # The diagram from the loop's own resolved wiring (info.wiring): python-control's
        # constructor lays out the blocks, states and labels; the connection, input and
        # output matrices are the wiring's, not a second resolution of the signal names.
        wiring = info.wiring
        loop = cls.__new__(cls)
        ct.InterconnectedSystem.__init__(
            loop, list(info.blocks.values()), inputs=list(inputs), outputs=list(outputs),
            name=name, dt=dt,
        )  # fmt: skip
        loop.connection_type = "implicit"
        loop.connect_map = wiring.connect_map()
        loop.output_map = wiring.output_map()
        index = {lab: k for k, lab in enumerate(inputs)}
        loop.input_map = np.zeros((wiring.ninputs, len(index)))
        for role, sys in info.blocks.items():
            for i, lab in enumerate(sys.input_labels):
                if lab in index:
                    loop.input_map[wiring.inputs[role].start + i, index[lab]] = 1.0
        loop.updfcn = _DiagramCallback(loop, "_rhs")
        loop.outfcn = _DiagramCallback(loop, "_out")
        loop.info = info
        return loop

    def __getstate__(self) -> dict:
        # python-control's diagram callbacks are closures (not picklable): dropped here and
        # made again by __setstate__, so that a loop pickles with the standard library.
        state = dict(self.__dict__)
        state.pop("updfcn", None)
        state.pop("outfcn", None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.updfcn = _DiagramCallback(self, "_rhs")
        self.outfcn = _DiagramCallback(self, "_out")

    @property
    def ftc(self) -> LoopInfo:
        """Alias of :attr:`info` (the name the engines and the linear tools read)."""
        return self.info

    def state_slices(self) -> dict[str, slice]:
        """Role → slice of the loop's state vector."""
        return dict(self.info.wiring.states)

    def initial_state(self, overrides: dict | None = None, **conditions) -> np.ndarray:
        """The loop's initial state from named initial conditions.

        Each block's part is, in this order: ``overrides[role]``; the state given at
        assembly (``initial=`` of :func:`closed_loop`, ``x0=`` of :meth:`add` /
        :meth:`insert`: an array, or a rule called with the conditions); its kernel's
        :attr:`~ftcblocks.kernels.Kernel.initial_state` called with the conditions; zero.

        Parameters
        ----------
        overrides : dict, optional
            Role → initial state of that block.
        **conditions
            Named initial values the blocks' rules read (``chi1=[...]``, ``chi2=[...]``).

        Returns
        -------
        ndarray
            The state vector, in the loop's order.
        """
        overrides = overrides or {}
        parts = []
        for role, sys in loop_roles(self):
            rule = overrides.get(role, self.info.initial.get(role))
            if rule is None:
                kern = kernel_of(sys)
                rule = None if kern is None else kern.initial_state
            if rule is None:
                part = np.zeros(sys.nstates)
            else:
                part = rule(conditions) if callable(rule) else rule
                part = np.asarray(part, dtype=float).reshape(-1)
            if part.shape != (sys.nstates,):
                raise ValueError(
                    f"the initial state of {role!r} has {part.size} values; the block has "
                    f"{sys.nstates} states"
                )
            parts.append(part)
        return np.concatenate(parts) if parts else np.zeros(0)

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

    def _rebuild(self, given: dict, insertions: Sequence[Insertion], *, logged=(),
                 initial=None, bindings=None) -> Loop:  # fmt: skip
        info = self.info
        kept = ("performance", "enforces_bound", "name", "scenario", "labels", "outputs")
        new = closed_loop(
            insertions=insertions,
            **{key: getattr(info, key) for key in kept},
            logged=(*info.logged, *logged),
            bindings={**info.bindings, **(bindings or {})},
            initial={**info.initial, **(initial or {})},
            exogenous=info.exogenous,
            **given,
        )
        new.info.conditions = dict(info.conditions)
        if info.x0 is not None:
            new.info.x0 = _carry_state(self, new, renew=set(initial or {}))
        return new

    def replace(self, bindings: dict | None = None, **blocks) -> Loop:
        """The same loop with blocks replaced by role (inserted blocks included).

        Parameters
        ----------
        bindings : dict, optional
            Bindings to change (see :func:`closed_loop`), e.g. for a new plant of another
            name: ``{'controller': {'plant': 'truth'}}``.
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
        return self._rebuild(given, insertions, bindings=bindings)

    def add(self, role: str, block, *, x0: ArrayLike | None = None) -> Loop:
        """The loop with an extra block, connected by its signal names.

        Parameters
        ----------
        role : str
            Its role (a new one).
        block : InputOutputSystem
            The block; its inputs read the loop's signals of the same names, and its outputs
            become loop outputs (logged: ``resp.outputs`` rows named by them; they also feed
            any block that reads them).
        x0 : array_like, optional
            Its initial state (default: its kernel's ``initial_state``, else zero).
        """
        if role in self.info.blocks:
            raise ValueError(f"role {role!r} is taken; use replace() to swap that block")
        given = {**self.info.given, role: block}
        initial = {} if x0 is None else {role: np.asarray(x0, dtype=float)}
        return self._rebuild(given, self.info.insertions, logged=(role,), initial=initial)

    def insert(
        self,
        block,
        signal: str,
        *,
        to: str | Sequence[str] | None = None,
        output: str | None = None,
        role: str | None = None,
        x0: ArrayLike | None = None,
    ) -> Loop:
        """The loop with ``block`` inserted on ``signal`` for the readers ``to``.

        Parameters
        ----------
        block : InputOutputSystem
            As many inputs as ``signal`` has elements, and at least as many outputs.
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
        x0 : array_like, optional
            Its initial state (default: its kernel's ``initial_state``, else zero).

        Returns
        -------
        Loop
            A new loop; the initial state keeps every existing block's part, the new block
            starts at ``x0``.  The block may have more outputs than ``signal`` has elements:
            the first ones replace ``signal`` for ``to``, the others (a wheel's momentum) keep
            their names; all are logged.
        """
        ins = Insertion(block, signal, to=to, output=output, role=role,
                        x0=None if x0 is None else np.asarray(x0, dtype=float))  # fmt: skip
        role = ins.role or block.name
        return self._rebuild(self.info.given, (*self.info.insertions, ins), logged=(role,))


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


def _carry_state(old: Loop, new: Loop, *, renew: set = frozenset()) -> np.ndarray:
    """The new loop's initial state: each role's part from the old loop where it fits, the
    others from their own initial state (given, their kernel's rule, else zero)."""
    old_x0, old_sl = old.info.x0, old.state_slices()
    fresh = new.initial_state(**new.info.conditions) if _has_rules(new) else None
    new_sl = new.state_slices()
    parts = []
    for role, sys in loop_roles(new):
        sl = old_sl.get(role)
        if sl is not None and sl.stop - sl.start == sys.nstates and role not in renew:
            parts.append(old_x0[sl])
        elif fresh is not None:
            parts.append(fresh[new_sl[role]])
        else:
            parts.append(np.zeros(sys.nstates))
    return np.concatenate(parts) if parts else np.zeros(0)


def _has_rules(loop: Loop) -> bool:
    # Whether initial_state can run with the recorded conditions (rules needing conditions
    # that were never given would raise; their blocks keep the old part or zero then).
    try:
        loop.initial_state(**loop.info.conditions)
    except ValueError:
        return False
    return True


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
        if sys.ninputs != n or sys.noutputs < n:
            raise ValueError(
                f"the block inserted on {ins.signal!r} needs {n} inputs and at least {n} "
                f"outputs (one per element, then any extra outputs); {sys.name!r} has "
                f"{sys.ninputs} and {sys.noutputs}"
            )
        out = ins.output or f"{ins.signal}_{role}"
        out_names = [lab.replace(ins.signal, out, 1) for lab in names]
        if out in produced:
            raise ValueError(f"signal {out!r} already exists in the loop; give another output=")
        extra = list(sys.output_labels)[n:]
        clash = sorted({_base(lab) for lab in extra} & (set(produced) | {out}))
        if clash:
            raise ValueError(
                f"the extra outputs of {sys.name!r} reuse signal names of the loop {clash}; "
                "rename them (block.update_names(outputs=...))"
            )
        rename = dict(zip(names, out_names, strict=True))
        for r in to:
            inputs[r] = [rename.get(lab, lab) for lab in inputs[r]]
        inputs[role], outputs[role], blocks[role] = list(names), out_names + extra, sys
        resolved.append(replace(ins, to=to, output=out, role=role))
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
    outputs: Sequence[str] | None = None,
    logged: Sequence[str] = (),
    bindings: dict | None = None,
    initial: dict | None = None,
    exogenous: Sequence[str] = (),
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
    outputs : sequence of str, optional
        Base names of the signals the loop outputs, in this order (those some block
        produces); default every output of every block, in role order.
    logged : sequence of str, optional
        Roles (with ``outputs``) whose every output follows the selected ones.
    bindings : dict, optional
        Role → {namespace: block name or None}: the block's reads of parameter keys
        ``namespace.*`` (another block's: a controller's nominal model falls back to
        ``plant.*``, a fault reads ``plant.J``) are read from that block's keys instead;
        None keeps the keys and lets the block use its own default where no block gives
        one (a nominal model that stays the paper's while the truth plant is another).  A
        read no block answers, not bound to None, is an error rather than a silent
        fallback to the reading block's default.  The bindings are kept in
        ``loop.info.bindings`` and every read's resolution in ``loop.info.reads``.
    initial : dict, optional
        Role → initial state (array) or rule ``rule(conditions) -> x0``
        (:meth:`Loop.initial_state`), for blocks whose kernel declares none.
    exogenous : sequence of str, optional
        Source roles (of :data:`EXOGENOUS_ROLES`: ``'reference'``,
        ``'disturbance'``) to leave out of the diagram: the signals they produce (``yd``,
        ``yd_dot``, ``yd_ddot``; ``d``) become the loop's inputs, in that order, for
        :func:`control.input_output_response` or ``simulate(..., inputs=U)``.  Their
        blocks must still be given (they name the signals).
    **blocks
        Role → block; all in one timebase (python-control cannot mix them; stateless blocks
        with ``dt=None`` adopt it).

    Returns
    -------
    Loop
        No external inputs unless ``exogenous`` (then the exogenous signals, in order); the
        outputs above.
    """
    if not blocks:
        raise ValueError("a loop needs blocks, given by role (plant=..., controller=..., ...)")
    for role in blocks:
        _check_role(role)
    exo = _exogenous_roles(exogenous, blocks)
    wired, resolved = _wire(blocks, insertions)
    loop_inputs = [lab for role in exo for lab in wired[role].output_labels]
    wired = {role: sys for role, sys in wired.items() if role not in exo}
    dts = {role: sys.dt for role, sys in wired.items()}
    distinct = {dt for dt in dts.values() if dt is not None}
    if len(distinct) > 1:
        raise ValueError(
            f"all blocks must share one timebase (python-control cannot mix "
            f"continuous and discrete blocks); got dt by role {dts}"
        )
    dt = distinct.pop() if distinct else 0
    wired, reads = _bind(wired, bindings or {})
    _check_shared_defaults(wired)
    initial = dict(initial or {})
    for ins in resolved:
        if ins.x0 is not None:
            initial[ins.role] = ins.x0
    unknown = sorted(set(initial) - set(wired))
    if unknown:
        raise ValueError(f"initial states given for roles {unknown} not in the loop {list(wired)}")
    # Inserted blocks are logged: their outputs (a lag's u_lag, a sensor's chi1_meas) follow
    # the selected ones, as when they are inserted one at a time with Loop.insert.
    logged = tuple(dict.fromkeys((*logged, *(ins.role for ins in resolved if ins.role in wired))))
    labels_out = _select_outputs(wired, outputs, logged)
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
        outputs=None if outputs is None else tuple(outputs),
        logged=tuple(logged),
        bindings={r: dict(b) for r, b in (bindings or {}).items()},
        reads=reads,
        initial=initial,
        wiring=resolve_wiring(wired, labels_out),
        exogenous=exo,
    )
    return Loop._build(info, inputs=loop_inputs, outputs=labels_out, name=name, dt=dt)


def _select_outputs(wired: dict, outputs, logged) -> list[str]:
    if outputs is None:
        return list(dict.fromkeys(lab for sys in wired.values() for lab in sys.output_labels))
    unknown = sorted(set(logged) - set(wired))
    if unknown:
        raise ValueError(f"logged roles {unknown} are not in the loop {list(wired)}")
    produced: dict[str, list] = {}
    for sys in wired.values():
        for lab in sys.output_labels:
            produced.setdefault(_base(lab), []).append(lab)
    out = [lab for base in outputs for lab in produced.get(base, [])]
    for role, sys in wired.items():
        if role in logged:
            out += [lab for lab in sys.output_labels if lab not in out]
    return out


def _namespace(key: str) -> str:
    return key.split(".", 1)[0]


def _bind(wired: dict, bindings: dict) -> tuple[dict, dict]:
    """Resolve every block's reads of other blocks' parameter keys (see closed_loop)."""
    unknown = sorted(set(bindings) - set(wired))
    if unknown:
        raise ValueError(f"bindings given for roles {unknown} not in the loop {list(wired)}")
    names = {sys.name for sys in wired.values()}
    for role, spaces in bindings.items():
        if not isinstance(spaces, dict):
            raise ValueError(
                f"bindings[{role!r}] must map a namespace to a block name, e.g. "
                f"{{'plant': 'truth'}}; got {spaces!r}"
            )
        bad = sorted(v for v in spaces.values() if v is not None and v not in names)
        if bad:
            raise ValueError(
                f"bindings[{role!r}] names blocks {bad} not in the loop; its blocks are "
                f"{sorted(names)}"
            )
    out, record = dict(wired), {}
    for role, sys in wired.items():
        kern = kernel_of(sys)
        if kern is None:
            continue
        spaces = dict(bindings.get(role, {}))
        given = {}
        for other, blk in wired.items():
            if other != role:
                given.update(getattr(blk, "params", {}))
        reads = {}
        changed = False
        for entry in kern.layout.params:
            if not entry.is_parameter or entry.default is None:
                continue  # the block's own key (its defaults are in its params)
            keys = [k for k in (entry.key, entry.fallback) if k]
            mapped = [_rebind(k, spaces) for k in keys]
            changed |= mapped != keys
            answer = next((m for m in mapped if m in given), None)
            reads[entry.key] = answer
            if answer is None and spaces.get(_namespace(mapped[-1]), "") is not None:
                raise ValueError(
                    f"block {role!r} reads parameter {' or '.join(mapped)}, which no other "
                    "block of this loop gives (it would silently use its own default); bind "
                    f"the namespace to the block that owns it: bindings={{{role!r}: "
                    f"{{{_namespace(keys[-1])!r}: '<block name>'}}}} (blocks: "
                    f"{sorted(names)}), or to None to use its default"
                )
        if reads:
            record[role] = reads
        if changed:
            out[role] = _rebound(sys, kern, spaces)
    return out, record


def _rebind(key: str, spaces: dict) -> str:
    space, _, rest = key.partition(".")
    target = spaces.get(space)
    return f"{target}.{rest}" if rest and target is not None else key


def _rebound(sys, kern, spaces: dict):
    """A copy of a kernel block whose layout reads the bound namespaces."""
    params = [
        replace(e, key=_rebind(e.key, spaces) if e.default is not None else e.key,
                fallback=_rebind(e.fallback, spaces) if e.fallback else e.fallback)
        for e in kern.layout.params
    ]  # fmt: skip
    new = replace(kern, layout=ParamLayout(params))
    return kernel_system(
        new,
        inputs=list(sys.input_labels),
        outputs=list(sys.output_labels),
        states=list(sys.state_labels) if sys.nstates else None,
        params=dict(sys.params),
        dt=sys.dt,
    )


def _exogenous_roles(exogenous, blocks: dict) -> tuple:
    exo = _as_tuple(exogenous) or ()
    bad = [role for role in exo if role not in EXOGENOUS_ROLES]
    if bad:
        raise ValueError(f"exogenous roles must be among {EXOGENOUS_ROLES}; got {bad}")
    missing = [role for role in exo if role not in blocks]
    if missing:
        raise ValueError(
            f"exogenous role(s) {missing} have no block: give them (their signals name the "
            "loop's inputs)"
        )
    return tuple(dict.fromkeys(exo))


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


_MOVED = ("paper_loop", "PLANTS", "OBSERVERS", "CONTROLLERS", "loop_initial_state")
_RENAMED = {"ROLES": "PAPER_ROLES", "LOOP_OUTPUTS": "PAPER_OUTPUTS"}


def __getattr__(name: str):
    # The paper's factory lives in ftcblocks.paper; the old import path keeps working for
    # one release with a warning.
    if name in _MOVED:
        import importlib
        import warnings

        # Imported by name when asked: the paper's module builds on this one.
        paper = importlib.import_module("ftcblocks.paper")

        warnings.warn(
            f"ftcblocks.loop.{name} moved to ftcblocks.paper.{name}; import it from there "
            "(or from ftcblocks)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(paper, name)
    if name in _RENAMED:
        import importlib
        import warnings

        # Imported by name when asked: the paper's module builds on this one.
        paper = importlib.import_module("ftcblocks.paper")

        warnings.warn(
            f"ftcblocks.loop.{name} is the paper's: use ftcblocks.paper.{_RENAMED[name]} (the "
            "generic assembly has no fixed roles or outputs)",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(paper, _RENAMED[name])
    raise AttributeError(f"module 'ftcblocks.loop' has no attribute {name!r}")
