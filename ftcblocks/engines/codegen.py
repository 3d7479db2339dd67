"""One fused step of a diagram as Python source text, for numba.

:func:`plan_diagram` reads a flattened diagram (:func:`~ftcblocks.flatten.flatten`: the
evaluation order and the connection maps) and each block's :class:`~ftcblocks.kernels.Kernel`;
:func:`generate_source` writes a module that imports the blocks' own module-level kernel
functions (by module and name) and calls them in that order on one flat signal buffer,
with every connection a constant index (and gain, where a map entry is not 1).  Nothing
from user text (block or signal names, parameter values) goes into the source: only
indices, float literals, and module/function identifiers that are checked to be
identifiers and to resolve to the very kernel objects.

The signal buffer of one run is ``[subsystem outputs | subsystem inputs]``
(``connect_map``'s columns, then its rows); a block's inputs are a slice of it, its
outputs another, its states a slice of the diagram state, its parameters a slice of the
run's packed parameter vector.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

import numpy as np

from ..flatten import FlatDiagram
from ..kernels import Kernel, kernel_of, state_space_kernel

__all__ = [
    "BlockPlan",
    "DiagramPlan",
    "plan_diagram",
    "generate_source",
    "kernel_modules",
    "missing_kernels",
]


@dataclass(frozen=True)
class BlockPlan:
    """Where one block lives in the fused step.

    Parameters
    ----------
    index : int
        Position in the diagram's ``syslist``.
    kernel : Kernel
        Its math.
    states : tuple of int
        (start, stop) in the diagram state.
    inputs, outputs : tuple of int
        (start, stop) in the signal buffer.
    params : tuple of int
        (start, stop) in the run's parameter vector.
    gathers : tuple
        Per input row: a tuple of (buffer index, gain) pairs feeding it (empty: held at 0).
    """

    index: int
    kernel: Kernel
    states: tuple
    inputs: tuple
    outputs: tuple
    params: tuple
    gathers: tuple


@dataclass(frozen=True)
class DiagramPlan:
    """Everything the generated step needs, as plain numbers and kernels.

    Parameters
    ----------
    blocks : list of BlockPlan
        In ``syslist`` order.
    order : list of int
        Indices into ``blocks`` in evaluation order.
    late : list of int
        Blocks whose inputs are gathered again after every output is computed (inputs
        read, on channels without feedthrough, before their sources were computed).
    nstates, nbuf, nparams : int
        Diagram state length, signal-buffer length, packed parameter length.
    outputs : tuple
        Per diagram output: (buffer index, gain) pairs (``output_map``).
    sampled : bool
        Sampled-data (update kernels) or continuous (derivative kernels).
    for_update : tuple of int
        The blocks the state update needs (the flattener's ``needed_for_update``): between
        recorded samples only these are evaluated.
    """

    blocks: list
    order: list
    late: list
    nstates: int
    nbuf: int
    nparams: int
    outputs: tuple
    sampled: bool
    for_update: tuple = ()


def block_kernel(blk, sampled: bool) -> Kernel | None:
    """The kernel of a flattened block: its own, a generic one for state space, or None.

    Parameters
    ----------
    blk : FlatBlock
        The block.
    sampled : bool
        The diagram's timebase.
    """
    kern = kernel_of(blk.sys)
    if kern is not None:
        return kern
    if blk.kind == "ss":
        return state_space_kernel(blk.sys, sampled=sampled, name=blk.name)
    return None


def _reference(fn) -> tuple[str, str] | None:
    """(module, name) importing exactly ``fn``, or None if it cannot be imported so."""
    module, name = getattr(fn, "__module__", None), getattr(fn, "__name__", None)
    if not module or not name or not name.isidentifier():
        return None
    if not all(part.isidentifier() for part in module.split(".")):
        return None
    try:
        found = getattr(importlib.import_module(module), name, None)
    except ImportError:
        return None
    return (module, name) if found is fn and hasattr(fn, "py_func") else None


def missing_kernels(flat: FlatDiagram) -> dict[str, str]:
    """Blocks the compiled engine cannot run, with the reason (empty: it can run all).

    Parameters
    ----------
    flat : FlatDiagram
        The flattened diagram.
    """
    out = {}
    for blk in flat.blocks:
        kern = block_kernel(blk, flat.sampled)
        if kern is None:
            out[blk.name] = "no kernel (a Python block)"
            continue
        want = kern.update if flat.sampled else kern.derivative
        if kern.nstates and want is None:
            kind = "update" if flat.sampled else "derivative"
            out[blk.name] = f"its kernel has no {kind} for this timebase"
            continue
        for fn in (kern.output, kern.state_function):
            if fn is not None and _reference(fn) is None:
                out[blk.name] = f"kernel function {fn!r} is not a module-level numba function"
    return out


def _rows(matrix: np.ndarray, offset: int = 0) -> tuple:
    rows = []
    for row in np.asarray(matrix, dtype=float):
        cols = np.flatnonzero(row)
        rows.append(tuple((int(c) + offset, float(row[c])) for c in cols))
    return tuple(rows)


def plan_diagram(flat: FlatDiagram) -> DiagramPlan:
    """The fused step's layout for a diagram whose every block has a kernel.

    Parameters
    ----------
    flat : FlatDiagram
        From :func:`~ftcblocks.flatten.flatten`.
    """
    missing = missing_kernels(flat)
    if missing:
        raise ValueError(f"blocks without a usable kernel: {missing}")
    cmap = flat.connect_map  # the resolved wiring (ftcblocks.wiring)
    ny = cmap.shape[1]
    blocks, offset = [], 0
    for i, blk in enumerate(flat.blocks):
        kern = block_kernel(blk, flat.sampled)
        if (kern.nstates, kern.ninputs, kern.noutputs) != (
            blk.nstates,
            blk.ninputs,
            blk.noutputs,
        ):
            raise ValueError(
                f"block {blk.name!r}: kernel sizes ({kern.nstates}, {kern.ninputs}, "
                f"{kern.noutputs}) differ from the block's ({blk.nstates}, {blk.ninputs}, "
                f"{blk.noutputs})"
            )
        size = kern.layout.size
        blocks.append(
            BlockPlan(
                i,
                kern,
                (blk.states.start, blk.states.stop),
                (ny + blk.inputs.start, ny + blk.inputs.stop),
                (blk.outputs.start, blk.outputs.stop),
                (offset, offset + size),
                _rows(cmap[blk.inputs]),
            )
        )
        offset += size
    # The flattener's order and re-gathers: one evaluation order for every engine.
    return DiagramPlan(
        blocks,
        list(flat.order),
        list(flat.late),
        flat.nstates,
        ny + cmap.shape[0],
        offset,
        _rows(flat.output_map),
        flat.sampled,
        tuple(sorted(flat.needed_for_update)),
    )


def _float(value: float) -> str:
    text = repr(float(value))
    if text in ("inf", "-inf", "nan"):
        raise ValueError(f"a connection gain must be finite; got {text}")
    return text


def _sum(terms, source: str) -> str:
    if not terms:
        return "0.0"
    parts = []
    for col, gain in terms:
        ref = f"{source}[{col}]"
        parts.append(ref if gain == 1.0 else f"{_float(gain)} * {ref}")
    return " + ".join(parts)


#: Copies (one source, gain 1) of one gather, at least this many, go through a loop over
#: a constant index table instead of one statement each: numba lowers every statement
#: separately (about 8 ms each; a diagram has hundreds), a loop once.  The table costs
#: an indirect load per copy at run time.
COPY_LOOP_MIN = 4


def _copy_rows(rows, offset: int = 0) -> tuple[list, list]:
    """Split gather rows into copies ``(destination, source)`` and the other rows."""
    copies, others = [], []
    for r, terms in enumerate(rows):
        if len(terms) == 1 and terms[0][1] == 1.0:
            copies.append((offset + r, terms[0][0]))
        else:
            others.append((offset + r, terms))
    if len(copies) < COPY_LOOP_MIN:
        others = [(offset + r, terms) for r, terms in enumerate(rows)]
        copies = []
    return copies, others


def _table(name: str, values) -> str:
    return f"{name} = np.array([{', '.join(str(int(v)) for v in values)}], dtype=np.int64)"


def _gather_tables(plan: DiagramPlan) -> list[str]:
    """Module-level index tables of the copy loops (numba freezes them as constants)."""
    lines = []
    for bp in plan.blocks:
        copies, _ = _copy_rows(bp.gathers, bp.inputs[0])
        if copies:
            lines.append(_table(f"DST_{bp.index}", [d for d, _ in copies]))
            lines.append(_table(f"SRC_{bp.index}", [c for _, c in copies]))
    copies, _ = _copy_rows(plan.outputs)
    if copies:
        lines.append(_table("DST_OUT", [d for d, _ in copies]))
        lines.append(_table("SRC_OUT", [c for _, c in copies]))
    return lines


def _gather_lines(bp: BlockPlan, indent: str) -> list[str]:
    copies, others = _copy_rows(bp.gathers, bp.inputs[0])
    lines = [f"{indent}buf[{d}] = {_sum(terms, 'buf')}" for d, terms in others]
    if copies:
        i = bp.index
        lines += [
            f"{indent}for q in range(DST_{i}.size):",
            f"{indent}    buf[DST_{i}[q]] = buf[SRC_{i}[q]]",
        ]
    return lines


# The generated code copies arrays element by element, never as ``a[r, :] = b``: numba
# types an array-into-slice assignment with a shape-mismatch error whose message it
# formats in compiled code, which cost 3.3 s of a 13.5 s diagram compile.
_RUNTIME = """

@numba.njit(cache=True, nogil=True)
def check_outputs(y, info):
    for i in range(y.size):
        if not math.isfinite(y[i]):
            info[0] = i
            info[1] = y[i]
            info[2] = math.nan
            return 2
    return 0


@numba.njit(cache=True, nogil=True)
def run_sampled(T, X0, P, every, keep, out, states, runs, status, ftime, finfo, fwhere):
    for q in range(runs.size):
        r = runs[q]
        run_one_sampled(
            T, X0[r].copy(), P[r], every, keep, out, states, r, status, ftime, finfo, fwhere
        )


@numba.njit(cache=True, nogil=True)
def rhs_one(t, x, p, dx, buf, info, where):
    code = outputs_pass(t, x, p, buf, info, where)
    if code != 0:
        return code
    return state_pass(t, x, p, buf, dx, info, where)


@numba.njit(cache=True, nogil=True)
def rhs_batch(t, Y, P, alive, dY, runs, status, ftime, finfo, fwhere):
    n = NSTATES
    buf = np.zeros(NBUF)
    info = np.zeros(INFO)
    where = np.zeros(1, np.int64)
    for q in range(runs.size):
        r = runs[q]
        dx = dY[r * n : (r + 1) * n]
        if alive[r] == 0:
            dx[:] = 0.0
            continue
        code = rhs_one(t, Y[r * n : (r + 1) * n], P[r], dx, buf, info, where)
        if code != 0:
            alive[r] = 0
            status[r] = code
            ftime[r] = t
            for i in range(INFO):
                finfo[r, i] = info[i]
            fwhere[r] = where[0]
            dx[:] = 0.0


@numba.njit(cache=True, nogil=True)
def outputs_at(ts, Ys, P, alive, keep, out, j0, states, runs, status, ftime, finfo, fwhere):
    n = NSTATES
    keep_states = states.shape[0] > 0
    for q in range(runs.size):
        r = runs[q]
        if alive[r] == 0:
            continue
        buf = np.zeros(NBUF)
        y = np.empty(NOUT)
        info = np.zeros(INFO)
        where = np.zeros(1, np.int64)
        for c in range(ts.size):
            x = Ys[c, r * n : (r + 1) * n].copy()
            code = outputs_pass(ts[c], x, P[r], buf, info, where)
            if code == 0:
                diagram_outputs(buf, y)
                code = check_outputs(y, info)
                if code != 0:
                    where[0] = -1
            if code != 0:
                alive[r] = 0
                status[r] = code
                ftime[r] = ts[c]
                for i in range(INFO):
                    finfo[r, i] = info[i]
                fwhere[r] = where[0]
                break
            for i in range(keep.size):
                out[j0 + c, i, r] = y[keep[i]]
            if keep_states:
                for i in range(n):
                    states[j0 + c, i, r] = x[i]
"""


def kernel_modules(plan: DiagramPlan) -> tuple[str, ...]:
    """The modules the generated source imports kernels from.

    Parameters
    ----------
    plan : DiagramPlan
        From :func:`plan_diagram`.
    """
    names = set()
    for bp in plan.blocks:
        for fn in (bp.kernel.output, bp.kernel.state_function):
            if fn is not None:
                names.add(fn.__module__)
    return tuple(sorted(names))


def _views(plan: DiagramPlan) -> list[str]:
    """Named views of one run's buffers, made once per run (slicing at every step costs
    reference-count updates that dominate small kernels)."""
    lines = []
    for bp in plan.blocks:
        i = bp.index
        lines.append(f"    x_{i} = x[{bp.states[0]}:{bp.states[1]}]")
        lines.append(f"    xn_{i} = xn[{bp.states[0]}:{bp.states[1]}]")
        lines.append(f"    u_{i} = buf[{bp.inputs[0]}:{bp.inputs[1]}]")
        lines.append(f"    y_{i} = buf[{bp.outputs[0]}:{bp.outputs[1]}]")
        lines.append(f"    p_{i} = p[{bp.params[0]}:{bp.params[1]}]")
    return lines


def _calls(plan: DiagramPlan, alias, *, views: bool, indent: str, fail: list[str], only=None):
    """Lines of the outputs pass and of the state pass (``fail``: lines run on a failure,
    with ``{i}`` the block index; ``only``: the blocks the outputs pass evaluates, all if
    None)."""

    def ref(bp, kind):
        if views:
            return f"{kind}_{bp.index}"
        lo, hi = {
            "x": bp.states,
            "xn": bp.states,
            "u": bp.inputs,
            "y": bp.outputs,
            "p": bp.params,
        }[kind]
        return f"{'buf' if kind in ('u', 'y') else kind}[{lo}:{hi}]"

    def call(fn, bp, dst):
        args = f"t, {ref(bp, 'x')}, {ref(bp, 'u')}, {ref(bp, 'p')}, {ref(bp, dst)}, info"
        return [f"{indent}code = {alias(fn)}({args})", f"{indent}if code != 0:"] + [
            indent + "    " + line.format(i=bp.index) for line in fail
        ]

    out = []
    for i in plan.order:
        if only is not None and i not in only:
            continue
        bp = plan.blocks[i]
        out.append(f"{indent}# block {bp.index}")
        out += _gather_lines(bp, indent)
        if bp.kernel.noutputs:
            out += call(bp.kernel.output, bp, "y")
    if plan.late:
        out.append(f"{indent}# inputs read before their sources were computed (no feedthrough)")
        for i in plan.late:
            if only is None or i in only:
                out += _gather_lines(plan.blocks[i], indent)
    state = []
    for bp in plan.blocks:
        if bp.kernel.nstates:
            state += call(bp.kernel.state_function, bp, "xn")
    return out, state


def generate_source(plan: DiagramPlan) -> str:
    """The generated module's source text.

    Parameters
    ----------
    plan : DiagramPlan
        From :func:`plan_diagram`.
    """
    imports: dict[tuple[str, str], str] = {}

    def alias(fn) -> str:
        ref = _reference(fn)
        if ref is None:
            raise ValueError(f"{fn!r} is not an importable module-level numba function")
        if ref not in imports:
            imports[ref] = f"_k{len(imports)}"
        return imports[ref]

    # The passes as functions (the continuous right-hand side and output times).
    fail = ["where[0] = {i}", "return code"]
    out_lines, state_lines = _calls(plan, alias, views=False, indent="    ", fail=fail)
    outputs = ["", "", "@numba.njit(cache=True, nogil=True)"]
    outputs.append("def outputs_pass(t, x, p, buf, info, where):")
    outputs += out_lines + ["    return 0"]
    state = ["", "", "@numba.njit(cache=True, nogil=True)"]
    state.append("def state_pass(t, x, p, buf, xn, info, where):")
    state += state_lines + ["    return 0"]
    # The sampled run: views made once, the passes inlined in the time loop.  At a recorded
    # sample every block runs and the diagram's outputs are checked; between samples only
    # the blocks the update needs (a non-finite output is then caught at the next sample,
    # or by the block whose state it reaches).
    fail = ["blk = {i}", "break"]
    out_lines, state_lines = _calls(plan, alias, views=True, indent="                ", fail=fail)
    update_lines, _ = _calls(
        plan, alias, views=True, indent="                ", fail=fail, only=set(plan.for_update)
    )
    run = [
        "",
        "",
        "@numba.njit(cache=True, nogil=True)",
        "def run_one_sampled(T, x0, p, every, keep, out, states, r, status, ftime, finfo, fwhere):",
        "    x = x0.copy()",
        "    xn = np.empty(NSTATES)",
        "    buf = np.zeros(NBUF)",
        "    y = np.empty(NOUT)",
        "    info = np.zeros(INFO)",
        "    keep_states = states.shape[0] > 0",
        *_views(plan),
        "    j = 0",
        "    for k in range(T.size):",
        "        t = T[k]",
        "        code = 0",
        "        blk = -1",
        "        record = k % every == 0",
        "        while True:  # one pass; break at the first failure",
        "            if record:",
        *out_lines,
        "                diagram_outputs(buf, y)",
        "                code = check_outputs(y, info)",
        "                if code != 0:",
        "                    break",
        "            else:",
        *update_lines,
        "                pass",
        *[line[4:] for line in state_lines],
        "            break",
        "        if code != 0:",
        "            status[r] = code",
        "            ftime[r] = t",
        "            for i in range(INFO):",
        "                finfo[r, i] = info[i]",
        "            fwhere[r] = blk",
        "            # The buffers are not pre-filled: mark every sample from here on NaN.",
        "            for jj in range(j, out.shape[0]):",
        "                for i in range(keep.size):",
        "                    out[jj, i, r] = np.nan",
        "                if keep_states:",
        "                    for i in range(NSTATES):",
        "                        states[jj, i, r] = np.nan",
        "            return",
        "        if record:",
        "            for i in range(keep.size):",
        "                out[j, i, r] = y[keep[i]]",
        "            if keep_states:",
        "                for i in range(NSTATES):",
        "                    states[j, i, r] = x[i]",
        "            j += 1",
        "        for i in range(NSTATES):",
        "            x[i] = xn[i]",
    ]
    diag = ["", "", "@numba.njit(cache=True, nogil=True)", "def diagram_outputs(buf, y):"]
    copies, others = _copy_rows(plan.outputs)
    diag += [f"    y[{j}] = {_sum(terms, 'buf')}" for j, terms in others]
    if copies:
        diag += ["    for q in range(DST_OUT.size):", "        y[DST_OUT[q]] = buf[SRC_OUT[q]]"]
    diag.append("    return None")
    head = [
        '"""A compiled ftcblocks diagram (generated by ftcblocks.engines.codegen; do not edit)."""',
        "",
        "import math",
        "",
        "import numba",
        "import numpy as np",
        "",
    ]
    head += [f"from {mod} import {name} as {a}" for (mod, name), a in imports.items()]
    head += [
        "",
        f"NSTATES = {plan.nstates}",
        f"NBUF = {plan.nbuf}",
        f"NOUT = {len(plan.outputs)}",
        f"NPARAMS = {plan.nparams}",
        "INFO = 3",
        *_gather_tables(plan),
    ]
    return "\n".join(head + outputs + state + diag) + "\n" + _RUNTIME + "\n".join(run) + "\n"
