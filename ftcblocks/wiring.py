"""A diagram's resolved wiring: which block output feeds which block input, and where each
block's states, inputs and outputs sit in the diagram's stacked vectors.

A :class:`~ftcblocks.loop.Loop` resolves its own wiring from the signal names when it is
assembled (:func:`resolve_wiring`) and keeps it in ``loop.info.wiring``; the flattener and
the compiled engine read it (:func:`wiring_of`).  For a diagram made directly with
:func:`control.interconnect` (not a Loop), :func:`wiring_of` reads python-control's
connection matrices instead: the one place the library reads them
(``tests/test_control_contract.py`` checks the two agree).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import control as ct
import numpy as np

__all__ = ["Connection", "Wiring", "resolve_wiring", "wiring_of"]


@dataclass(frozen=True)
class Connection:
    """One connection: output ``output`` of block ``source`` feeds input ``input`` of
    ``dest`` (indices within each block), times ``gain``.

    Parameters
    ----------
    source : str
        Role (or name) of the block that produces the signal.
    output : int
        Index of the signal among the source's outputs.
    dest : str
        Role (or name) of the block that reads it.
    input : int
        Index among the destination's inputs.
    gain : float, optional
        Factor on the signal (1 for a connection by name).
    """

    source: str
    output: int
    dest: str
    input: int
    gain: float = 1.0


@dataclass(frozen=True)
class Wiring:
    """The resolved wiring of a diagram.

    Parameters
    ----------
    roles : tuple of str
        The blocks, in the order of the diagram's state vector (``syslist``).
    names : tuple of str
        Their names (a Loop's block may have a role other than its name).
    states, inputs, outputs : dict
        Role → slice of the stacked state, input and output vectors of the blocks.
    connections : tuple of Connection
        Every block-to-block connection.
    loop_outputs : tuple of tuple
        Per diagram output, the (role, output index, gain) terms it sums.
    """

    roles: tuple
    names: tuple
    states: Mapping
    inputs: Mapping
    outputs: Mapping
    connections: tuple
    loop_outputs: tuple

    @property
    def ninputs(self) -> int:
        """Length of the stacked block inputs."""
        return max((s.stop for s in self.inputs.values()), default=0)

    @property
    def noutputs(self) -> int:
        """Length of the stacked block outputs."""
        return max((s.stop for s in self.outputs.values()), default=0)

    def connect_map(self) -> np.ndarray:
        """(stacked inputs × stacked outputs) matrix: input i = Σ_j M[i, j] · output j."""
        M = np.zeros((self.ninputs, self.noutputs))
        for c in self.connections:
            M[self.inputs[c.dest].start + c.input, self.outputs[c.source].start + c.output] += (
                c.gain
            )
        return M

    def output_map(self) -> np.ndarray:
        """(diagram outputs × stacked outputs) matrix of the diagram's outputs (no external
        inputs enter them in a closed loop: the columns past the block outputs are zero)."""
        M = np.zeros((len(self.loop_outputs), self.noutputs + self.ninputs))
        for k, terms in enumerate(self.loop_outputs):
            for role, index, gain in terms:
                M[k, self.outputs[role].start + index] += gain
        return M


def _offsets(blocks: Sequence, attr: str) -> list[slice]:
    out, start = [], 0
    for sys in blocks:
        n = getattr(sys, attr)
        out.append(slice(start, start + n))
        start += n
    return out


def resolve_wiring(blocks: Mapping, outputs: Sequence[str]) -> Wiring:
    """The wiring of blocks connected by signal name (python-control's implicit rule).

    Parameters
    ----------
    blocks : mapping
        Role → block, in diagram order.
    outputs : sequence of str
        Labels of the diagram's outputs.

    Raises
    ------
    ValueError
        If two blocks output a signal of the same name (which one feeds a reader would be
        ambiguous), or an output label is produced by no block.
    """
    roles = tuple(blocks)
    systems = list(blocks.values())
    st, ins, outs = (dict(zip(roles, _offsets(systems, a), strict=True))
                     for a in ("nstates", "ninputs", "noutputs"))  # fmt: skip
    producer: dict[str, tuple[str, int]] = {}
    for role, sys in blocks.items():
        for j, lab in enumerate(sys.output_labels):
            if lab in producer:
                raise ValueError(
                    f"signal {lab!r} is output by both {producer[lab][0]!r} and {role!r}; "
                    "rename one of them"
                )
            producer[lab] = (role, j)
    connections = []
    for role, sys in blocks.items():
        for i, lab in enumerate(sys.input_labels):
            if lab in producer:
                src, j = producer[lab]
                connections.append(Connection(src, j, role, i))
    loop_outputs = []
    for lab in outputs:
        if lab not in producer:
            raise ValueError(f"output {lab!r} is produced by no block")
        src, j = producer[lab]
        loop_outputs.append(((src, j, 1.0),))
    names = tuple(sys.name for sys in systems)
    return Wiring(roles, names, st, ins, outs, tuple(connections), tuple(loop_outputs))


def _read_interconnect(sys: ct.InterconnectedSystem) -> Wiring:
    # python-control's internals (connect_map, output_map, syslist): pinned and checked by
    # tests/test_control_contract.py.
    names = {idx: name for name, idx in sys.syslist_index.items()}
    roles = tuple(names.get(i, s.name) for i, s in enumerate(sys.syslist))
    st, ins, outs = (dict(zip(roles, _offsets(sys.syslist, a), strict=True))
                     for a in ("nstates", "ninputs", "noutputs"))  # fmt: skip
    owner_in = [(r, i) for r in roles for i in range(ins[r].stop - ins[r].start)]
    owner_out = [(r, j) for r in roles for j in range(outs[r].stop - outs[r].start)]
    cmap = np.asarray(sys.connect_map, dtype=float)
    connections = tuple(
        Connection(owner_out[c][0], owner_out[c][1], owner_in[r][0], owner_in[r][1],
                   float(cmap[r, c]))
        for r, c in zip(*np.nonzero(cmap), strict=True)
    )  # fmt: skip
    omap = np.asarray(sys.output_map, dtype=float)
    if omap.shape[1] > len(owner_out) and np.any(omap[:, len(owner_out):]):
        raise ValueError("a diagram output reads an external input directly; not supported")
    loop_outputs = tuple(
        tuple((owner_out[c][0], owner_out[c][1], float(omap[k, c]))
              for c in np.flatnonzero(omap[k, : len(owner_out)]))
        for k in range(omap.shape[0])
    )  # fmt: skip
    return Wiring(roles, roles, st, ins, outs, connections, loop_outputs)


def wiring_of(sys: ct.InterconnectedSystem) -> Wiring:
    """The wiring of a diagram: a Loop's own (``loop.info.wiring``), else read from the
    python-control interconnect.

    Parameters
    ----------
    sys : InterconnectedSystem
        A diagram.
    """
    info = getattr(sys, "info", None)
    wiring = getattr(info, "wiring", None)
    if isinstance(wiring, Wiring):
        return wiring
    return _read_interconnect(sys)
