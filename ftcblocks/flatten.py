"""Flatten a python-control interconnected diagram once: evaluation order and wiring.

:func:`flatten` reads a diagram's resolved wiring (:func:`~ftcblocks.wiring.wiring_of`: a
Loop's own, python-control's connection maps for a bare interconnect), finds which subsystem
outputs depend directly on which inputs (direct feedthrough), and orders the subsystems so that
every output is computed exactly once per evaluation, after the outputs it depends on.  That
order is the one every engine follows: the compiled engine generates its step from it
(:mod:`ftcblocks.engines.codegen`), the interpreter (:mod:`ftcblocks.engines.interpreted`)
calls the subsystems' own functions (``updfcn``, ``outfcn``; ``A, B, C, D`` for state-space
blocks) in it, one run at a time: no equation is rewritten here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from .wiring import wiring_of

__all__ = ["FlatBlock", "FlatDiagram", "flatten", "probe_feedthrough"]


def _as_vector(value, rows: int) -> np.ndarray:
    """A block's returned signal as a (rows,) array, or a ValueError naming the shape."""
    arr = np.asarray(value, dtype=float)
    if arr.size == rows:
        return arr.reshape(rows)
    raise ValueError(f"a block returned shape {arr.shape}; expected ({rows},)")


@dataclass
class FlatBlock:
    """One subsystem of a flattened diagram.

    Parameters
    ----------
    name : str
        Subsystem name.
    sys : InputOutputSystem
        The python-control subsystem.
    kind : {'ss', 'nl'}
        State-space (evaluated through A, B, C, D) or nonlinear (its updfcn/outfcn).
    states, inputs, outputs : slice
        Its rows in the diagram's state vector, subsystem-input list and output list.
    feedthrough : ndarray of bool, shape (noutputs, ninputs)
        Which outputs depend directly on which inputs.
    feedthrough_source : str
        How ``feedthrough`` was found (``'D matrix'``, ``'declared'``, ``'probed'``,
        ``'no outfcn'``, ``'assumed'``).
    update, output : callable
        Its ``(t, x, u, params)`` callbacks.
    params : dict
        The parameters python-control would pass it at flattening time (its own, then the
        diagram's); :meth:`FlatDiagram.block_params` rereads them at each simulation.
    """

    name: str
    sys: object
    kind: str
    states: slice
    inputs: slice
    outputs: slice
    feedthrough: np.ndarray
    feedthrough_source: str
    update: object = None
    output: object = None
    params: dict = field(default_factory=dict)

    @property
    def nstates(self) -> int:
        """Number of states."""
        return self.states.stop - self.states.start

    @property
    def ninputs(self) -> int:
        """Number of inputs."""
        return self.inputs.stop - self.inputs.start

    @property
    def noutputs(self) -> int:
        """Number of outputs."""
        return self.outputs.stop - self.outputs.start

    @property
    def has_feedthrough(self) -> bool:
        """Whether any output depends directly on an input."""
        return bool(self.feedthrough.any())


class _Gather:
    """Signals as rows of a stacked buffer (a zero row at the end for unconnected ones).

    The connection maps are 0/±gain matrices; a row with a single unit entry is a plain
    copy, which keeps the result bit-identical to python-control's matrix product.
    """

    def __init__(self, matrix: np.ndarray, zero_row: int):
        matrix = np.asarray(matrix, dtype=float)
        nnz = (matrix != 0).sum(axis=1)
        self.simple = bool(np.all(nnz <= 1))
        if self.simple:
            self.index = np.where(nnz == 1, np.argmax(matrix != 0, axis=1), zero_row)
            gains = matrix[np.arange(matrix.shape[0]), np.argmax(matrix != 0, axis=1)]
            gains = np.where(nnz == 1, gains, 1.0)
            self.gains = None if np.all(gains == 1.0) else gains
        else:
            cols = np.flatnonzero(np.any(matrix != 0, axis=0))
            self.cols, self.sub = cols, matrix[:, cols]

    def __call__(self, buffer: np.ndarray) -> np.ndarray:
        if self.simple:
            out = buffer[self.index]
            if self.gains is None:
                return out
            return out * self.gains.reshape((-1,) + (1,) * (buffer.ndim - 1))
        return self.sub @ buffer[self.cols]


class FlatDiagram:
    """A diagram flattened by :func:`flatten`: evaluation order, wiring and callbacks.

    Parameters
    ----------
    loop : InterconnectedSystem
        The diagram.
    blocks : list of FlatBlock
        Its subsystems, in ``loop.syslist`` order.
    order : list of int
        Indices into ``blocks`` in the order their outputs are computed.

    Attributes
    ----------
    late : list of int
        Blocks (in evaluation order) with an input read before its source block was
        computed (only on channels without feedthrough, so it did not matter for the
        outputs): their inputs are gathered again once every output is known.
    needed_for_update : set of int
        The blocks the state update needs (the stateful ones and every block upstream).
    """

    def __reduce__(self):
        # A cache on the loop: a pickled loop drops it, and it is built again on first use.
        return (_no_cache, ())

    def __init__(self, loop, blocks: list[FlatBlock], order: list[int]):
        self.loop = loop
        self.blocks = blocks
        self.order = order
        self.dt = loop.dt
        self.sampled = loop.dt not in (0, None)
        self.nstates = loop.nstates
        # The resolved wiring (a Loop's own; python-control's matrices for a bare diagram).
        wiring = wiring_of(loop)
        self.connect_map, self.output_map = wiring.connect_map(), wiring.output_map()
        self.noutputs_sub = self.connect_map.shape[1]
        self.ninputs_sub = self.connect_map.shape[0]
        # External inputs are held at 0 (simulate() passes U = 0 to python-control), so
        # input_map contributes nothing to the subsystem inputs.
        self._in_gather = [_Gather(self.connect_map[b.inputs], self.noutputs_sub) for b in blocks]
        self._out_gather = _Gather(self.output_map, self.noutputs_sub + self.ninputs_sub)
        self.stateful = [i for i, b in enumerate(blocks) if b.nstates]
        ny, nu = self.noutputs_sub, self.ninputs_sub
        self._nbuf = ny + nu + 1
        owner = np.full(ny, -1)
        for i, b in enumerate(blocks):
            owner[b.outputs] = i
        position = {blk: k for k, blk in enumerate(order)}
        self._plan, self._late, self.late = [], [], []
        for i in order:
            b = blocks[i]
            cols = np.flatnonzero(np.any(self.connect_map[b.inputs] != 0, axis=0))
            complete = all(position[int(owner[c])] < position[i] for c in cols)
            inputs = slice(ny + b.inputs.start, ny + b.inputs.stop)
            gather = self._in_gather[i] if b.ninputs else None
            if b.noutputs or b.ninputs:
                self._plan.append(
                    (i, b.states, b.outputs, inputs, gather, b.output, b.noutputs, complete)
                )
            if b.ninputs and not complete:
                self._late.append((i, inputs, gather))
                self.late.append(i)
        # Blocks the state update needs: the stateful ones and, upstream, every block
        # feeding them.  The others (a monitor, say) only matter for recorded outputs.
        needed, frontier = set(self.stateful), list(self.stateful)
        while frontier:
            j = frontier.pop()
            cols = np.flatnonzero(np.any(self.connect_map[blocks[j].inputs] != 0, axis=0))
            for c in cols:
                src = int(owner[c])
                if src not in needed:
                    needed.add(src)
                    frontier.append(src)
        self.needed_for_update = needed
        self._plans = {
            False: (self._plan, self._late),
            True: (
                [step for step in self._plan if step[0] in needed],
                [late for late in self._late if late[0] in needed],
            ),
        }

    @property
    def order_names(self) -> list[str]:
        """Subsystem names in evaluation order."""
        return [self.blocks[i].name for i in self.order]

    def block_params(self, overrides: dict | None = None) -> list[dict]:
        """Per-block parameter dicts as python-control builds them, plus ``overrides``.

        Parameters
        ----------
        overrides : dict, optional
            Values replacing the defaults in every block (python-control's ``params=``).
        """
        # Read now, not at flattening: the user may have changed loop.params since.
        merged = self.loop.params
        return [{**b.sys.params, **merged, **(overrides or {})} for b in self.blocks]

    def signals(self, t: float, x: np.ndarray, params: list[dict], *, update_only=False):
        """Every subsystem's outputs and inputs at (t, x).

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (nstates,)
            Diagram state.
        params : list of dict
            From :meth:`block_params`, one per block.
        update_only : bool, optional
            Compute only the blocks the state update needs (the buffer rows of the others
            stay 0: do not read the diagram's outputs from it).

        Returns
        -------
        ylist : ndarray, shape (noutputs_sub + ninputs_sub + 1,)
            Subsystem outputs, then subsystem inputs, then a zero.
        """
        buf = np.zeros(self._nbuf)
        plan, late = self._plans[update_only]
        for i, states, outs, inputs, gather, fn, rows, complete in plan:
            u = gather(buf) if gather is not None else np.zeros(0)
            if complete:
                buf[inputs] = u
            y = fn(t, x[states], u, params[i])
            buf[outs] = y if getattr(y, "shape", None) == (rows,) else _as_vector(y, rows)
        # Inputs read before all their sources were computed (only on channels without
        # feedthrough, which did not matter then) are gathered again now.
        for _, inputs, gather in late:
            buf[inputs] = gather(buf)
        return buf

    def outputs(self, buf: np.ndarray) -> np.ndarray:
        """The diagram's outputs (``output_map`` applied to the subsystem signals).

        Parameters
        ----------
        buf : ndarray
            The buffer :meth:`signals` returned (computed with ``update_only=False``).
        """
        return self._out_gather(buf)

    def update(self, t: float, x: np.ndarray, buf: np.ndarray, params: list[dict]):
        """Next state (sampled) or state derivative (continuous) of every subsystem.

        Parameters
        ----------
        t : float
            Time [s].
        x : ndarray, shape (nstates,)
            Diagram state.
        buf : ndarray
            From :meth:`signals` at the same (t, x).
        params : list of dict
            From :meth:`block_params`.
        """
        ny = self.noutputs_sub
        out = np.empty_like(x)
        for i in self.stateful:
            blk = self.blocks[i]
            u = buf[ny + blk.inputs.start : ny + blk.inputs.stop]
            out[blk.states] = _as_vector(blk.update(t, x[blk.states], u, params[i]), blk.nstates)
        return out


def _ss_callbacks(sys):
    A, B, C, D = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))

    def update(t, x, u, params):
        return A @ x + B @ u

    def output(t, x, u, params):
        return C @ x + D @ u

    return update, output


def _nl_callbacks(sys):
    q = sys.noutputs
    if sys.outfcn is None:

        def output(t, x, u, params):
            return x if q is None else x[:q]
    else:
        output = sys.outfcn
    return sys.updfcn, output


def _no_cache():
    return None


def probe_feedthrough(sys, output, *, x0=None, t: float = 0.0, params=None) -> np.ndarray:
    """Which outputs of a block move when each input is perturbed alone.

    Parameters
    ----------
    sys : NonlinearIOSystem
        The block.
    output : callable
        Its output callback ``(t, x, u, params)``.
    x0 : ndarray, optional
        State to probe at (zeros if omitted); a second point nearby is probed too.
    t : float, optional
        Time to probe at [s].
    params : dict, optional
        Parameters (the block's own if omitted).

    Returns
    -------
    ndarray of bool, shape (noutputs, ninputs)
        True where the output changed.  A probe that fails (exception, non-finite output)
        marks every entry True: assuming feedthrough is the safe side.
    """
    n, p, q = sys.nstates, sys.ninputs, sys.noutputs
    params = sys.params if params is None else params
    base_x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    rng = np.random.default_rng(1)
    result = np.zeros((q, p), dtype=bool)
    if p == 0:
        return result
    for scale in (0.0, 1e-2):
        u0 = scale * rng.standard_normal(p)
        x = base_x + scale * rng.standard_normal(n)
        step = 1e-4 * (1.0 + np.abs(u0)) * rng.choice([-1.0, 1.0], p)
        U = np.repeat(u0[:, None], p + 1, axis=1)
        U[np.arange(p), np.arange(1, p + 1)] += step
        try:
            with np.errstate(all="ignore"):
                Y = np.stack(
                    [_as_vector(output(t, x, U[:, c], params), q) for c in range(p + 1)], axis=1
                )
        except Exception:  # noqa: BLE001 - unknown behaviour: assume feedthrough
            return np.ones((q, p), dtype=bool)
        if not np.all(np.isfinite(Y)):
            return np.ones((q, p), dtype=bool)
        # A threshold, not !=: a block's arithmetic may round two nearby points differently.
        result |= np.abs(Y[:, 1:] - Y[:, :1]) > 1e-10 * (1.0 + np.abs(Y[:, :1]))
    return result


def _declared_feedthrough(value, q, p):
    arr = np.asarray(value, dtype=bool)
    if arr.ndim == 0:
        return np.full((q, p), bool(arr))
    if arr.shape != (q, p):
        raise ValueError(
            f"declared feedthrough must be a bool or a ({q}, {p}) bool array; got shape {arr.shape}"
        )
    return arr


def _find_cycle_blocks(edges: dict[int, set[int]], nodes: set[int]) -> list[int]:
    """Blocks on cycles: repeatedly drop nodes with no successor (or no predecessor) left."""
    remaining = set(nodes)
    changed = True
    while changed:
        changed = False
        for v in list(remaining):
            succ = edges[v] & remaining
            pred = {u for u in remaining if v in edges[u]}
            if not succ or not pred:
                remaining.discard(v)
                changed = True
    return sorted(remaining)


def flatten(
    loop: ct.InterconnectedSystem, *, feedthrough: dict | None = None, x0=None
) -> FlatDiagram:
    """Flatten an interconnected diagram: evaluation order, wiring and block callbacks.

    Parameters
    ----------
    loop : InterconnectedSystem
        A diagram built by :func:`control.interconnect` (or :func:`~ftcblocks.loop.closed_loop`)
        from NonlinearIOSystem and StateSpace subsystems.
    feedthrough : dict, optional
        Block name → bool or (noutputs, ninputs) bool array, overriding the automatic
        detection (state-space: ``D != 0``; a block attribute ``direct_feedthrough``;
        otherwise probing the output function).
    x0 : array_like, optional
        Diagram state at which output functions are probed (``loop.ftc.x0`` if present,
        else zeros).

    Returns
    -------
    FlatDiagram

    Raises
    ------
    ValueError
        If the diagram has an algebraic loop (the message names the blocks on it), or is
        not an interconnected system.
    """
    if not isinstance(loop, ct.InterconnectedSystem):
        raise ValueError(
            f"flatten needs a diagram made by control.interconnect; got {type(loop).__name__}"
        )
    feedthrough = feedthrough or {}
    if x0 is None:
        info = getattr(loop, "ftc", None)
        x0 = getattr(info, "x0", None)
    x0 = np.zeros(loop.nstates) if x0 is None else np.asarray(x0, dtype=float)
    wiring = wiring_of(loop)
    cmap = wiring.connect_map()
    blocks = []
    for idx, sys in enumerate(loop.syslist):
        role, name = wiring.roles[idx], wiring.names[idx]
        states, inputs, outputs = wiring.states[role], wiring.inputs[role], wiring.outputs[role]
        # python-control's own merge (InterconnectedSystem._update_params).
        params = {**sys.params, **loop.params}
        if isinstance(sys, ct.StateSpace):
            update, output = _ss_callbacks(sys)
            ft, source = np.asarray(sys.D) != 0, "D matrix"
            kind = "ss"
        elif isinstance(sys, ct.NonlinearIOSystem):
            update, output = _nl_callbacks(sys)
            kind = "nl"
            if sys.outfcn is None:
                ft, source = np.zeros((sys.noutputs, sys.ninputs), bool), "no outfcn"
            elif getattr(sys, "direct_feedthrough", None) is not None:
                ft = _declared_feedthrough(sys.direct_feedthrough, sys.noutputs, sys.ninputs)
                source = "declared"
            else:
                ft = probe_feedthrough(sys, output, x0=x0[states], params=params)
                source = "probed"
        else:
            raise ValueError(
                f"subsystem {name!r} is a {type(sys).__name__}; flatten handles "
                "NonlinearIOSystem and StateSpace subsystems"
            )
        if name in feedthrough:
            ft = _declared_feedthrough(feedthrough[name], sys.noutputs, sys.ninputs)
            source = "declared"
        blocks.append(
            FlatBlock(
                name,
                sys,
                kind,
                states,
                inputs,
                outputs,
                np.asarray(ft),
                source,
                update,
                output,
                params,
            )
        )
    unknown = set(feedthrough) - {b.name for b in blocks}
    if unknown:
        raise ValueError(
            f"feedthrough given for unknown block(s) {sorted(unknown)}; blocks "
            f"are {[b.name for b in blocks]}"
        )

    # Block j must wait for block i when an input of j that feeds j's outputs directly is
    # connected to an output of i.
    owner = np.empty(cmap.shape[1], dtype=int)
    for i, b in enumerate(blocks):
        owner[b.outputs] = i
    edges: dict[int, set[int]] = {i: set() for i in range(len(blocks))}
    for j, b in enumerate(blocks):
        direct = b.feedthrough.any(axis=0)
        rows = cmap[b.inputs][direct]
        for col in np.flatnonzero(np.any(rows != 0, axis=0)):
            edges[int(owner[col])].add(j)
    indeg = {j: 0 for j in edges}
    for i in edges:
        for j in edges[i]:
            indeg[j] += 1
    ready = [j for j in range(len(blocks)) if indeg[j] == 0]
    order = []
    while ready:
        i = ready.pop(0)
        order.append(i)
        for j in sorted(edges[i]):
            indeg[j] -= 1
            if indeg[j] == 0:
                ready.append(j)
    if len(order) < len(blocks):
        stuck = _find_cycle_blocks(edges, set(range(len(blocks))) - set(order))
        detail = "; ".join(
            f"{blocks[i].name} -> {sorted(blocks[j].name for j in edges[i] if j in stuck)}"
            for i in stuck
        )
        raise ValueError(
            f"algebraic loop through blocks {[blocks[i].name for i in stuck]} (each output "
            f"depends directly on the next block's: {detail}); break it with a block "
            "that has state, or declare a block's feedthrough if the probe was wrong "
            f"(feedthrough found by: "
            f"{ {blocks[i].name: blocks[i].feedthrough_source for i in stuck} })"
        )
    return FlatDiagram(loop, blocks, order)
