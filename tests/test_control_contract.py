"""The python-control internals ftcblocks reads, checked for shape and meaning.

A :class:`~ftcblocks.loop.Loop` is built with python-control's constructor from its own
resolved wiring (checked here to be the diagram ``control.interconnect`` makes); for a bare
interconnect, :mod:`ftcblocks.wiring` (and so the compiled engine and the interpreter) reads
an interconnected system's ``syslist``, ``syslist_index``, ``connect_map``, ``input_map``,
``output_map``, ``state_offset``, ``input_offset``, ``output_offset`` and each nonlinear
block's ``updfcn`` / ``outfcn``.  They are not python-control's public API, so pyproject pins
``control`` to the tested minor version, and these tests fail loudly if a new version
changes what they hold.  The meaning is checked against the public API (``dynamics``,
``output``) on a diagram with gains, a summing junction and a state-space block.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from numpy.testing import assert_allclose


@pytest.fixture(scope="module")
def diagram():
    def upd(t, x, u, params):
        return -params["a"] * x + u[0:2]

    def out(t, x, u, params):
        return np.array([x[0] + 2.0 * u[2], x[1] * x[0]])

    nl = ct.nlsys(
        upd, out, inputs=["p", "q", "r"], outputs=["y0", "y1"], states=2, params={"a": 3.0},
        name="nl",
    )  # fmt: skip
    lin = ct.ss(
        [[-1.0, 0.5], [0.0, -2.0]], [[1.0], [0.3]], [[1.0, 0.0], [0.2, 1.0]], [[0.0], [0.5]],
        inputs=["w"], outputs=["z0", "z1"], name="lin",
    )  # fmt: skip
    junction = ct.summing_junction(inputs=["y0", "-z0"], output="s", name="junction")
    loop = ct.interconnect(
        [nl, lin, junction],
        connections=[
            ["nl.p", "-lin.z1"],
            ["nl.q", "junction.s"],
            ["lin.w", "nl.y1"],
            ["junction.y0", "nl.y0"],
            ["junction.z0", "lin.z0"],
        ],
        inplist=["nl.r"],
        inputs=["v"],
        outlist=["nl.y0", "-lin.z1", "junction.s", "nl.q"],
        outputs=["o0", "o1", "o2", "o3"],
    )
    return loop, (nl, lin, junction)


def test_version_is_the_pinned_minor():
    major, minor = (int(p) for p in ct.__version__.split(".")[:2])
    assert (major, minor) == (0, 10), (
        f"python-control {ct.__version__}: flatten reads its internals; rerun this file "
        "and widen the pin in pyproject only if it passes"
    )


def test_syslist_order_names_and_offsets(diagram):
    loop, blocks = diagram
    assert list(loop.syslist) == list(blocks)
    assert loop.syslist_index == {"nl": 0, "lin": 1, "junction": 2}
    assert list(loop.state_offset) == [0, 2, 4]
    assert list(loop.input_offset) == [0, 3, 4]
    assert list(loop.output_offset) == [0, 2, 4]


def test_map_shapes(diagram):
    loop, _ = diagram
    n_in = sum(s.ninputs for s in loop.syslist)  # 3 + 1 + 2
    n_out = sum(s.noutputs for s in loop.syslist)  # 2 + 2 + 1
    assert loop.connect_map.shape == (n_in, n_out)
    assert loop.input_map.shape == (n_in, loop.ninputs)
    # Output map columns: subsystem outputs, then subsystem inputs.
    assert loop.output_map.shape == (loop.noutputs, n_out + n_in)


def test_map_entries_are_the_connection_gains(diagram):
    loop, _ = diagram
    C = np.zeros((6, 5))
    C[0, 3] = -1.0  # nl.p <- -lin.z1
    C[1, 4] = 1.0  # nl.q <- junction.s
    C[3, 1] = 1.0  # lin.w <- nl.y1
    C[4, 0] = 1.0  # junction.y0 <- nl.y0
    C[5, 2] = 1.0  # junction.z0 <- lin.z0
    assert_allclose(loop.connect_map, C, rtol=0, atol=0)
    Min = np.zeros((6, 1))
    Min[2, 0] = 1.0  # nl.r <- v
    assert_allclose(loop.input_map, Min, rtol=0, atol=0)
    Mout = np.zeros((4, 11))
    Mout[0, 0] = 1.0
    Mout[1, 3] = -1.0
    Mout[2, 4] = 1.0
    Mout[3, 5 + 1] = 1.0  # an output that is a subsystem input (nl.q)
    assert_allclose(loop.output_map, Mout, rtol=0, atol=0)


def _by_hand(loop, t, x, v):
    """The diagram's signals from the maps and the blocks' own callbacks (flatten's reading)."""
    nl, lin, junction = loop.syslist
    xs = [x[o : o + s.nstates] for o, s in zip(loop.state_offset, loop.syslist, strict=True)]
    u = np.zeros(6)
    y = np.zeros(5)
    # lin and the junction first (lin.z0 has no feedthrough; z1 depends on w = nl.y1)...
    for _ in range(4):  # a fixed point: enough sweeps for this diagram's chains
        u = loop.connect_map @ y + loop.input_map @ v
        y[0:2] = nl.outfcn(t, xs[0], u[0:3], nl.params)
        y[2:4] = lin.C @ xs[1] + lin.D @ u[3:4]
        y[4:5] = junction.D @ u[4:6]
    dx = np.concatenate([nl.updfcn(t, xs[0], u[0:3], nl.params), lin.A @ xs[1] + lin.B @ u[3:4]])
    return dx, loop.output_map @ np.concatenate([y, u])


def test_maps_mean_what_flatten_reads(diagram):
    loop, _ = diagram
    rng = np.random.default_rng(0)
    for _ in range(3):
        x, v = rng.standard_normal(loop.nstates), rng.standard_normal(1)
        dx, y = _by_hand(loop, 0.1, x, v)
        assert_allclose(loop.dynamics(0.1, x, v), dx, rtol=1e-12, atol=1e-12)
        assert_allclose(loop.output(0.1, x, v), y, rtol=1e-12, atol=1e-12)


def test_nonlinear_blocks_expose_their_callbacks(diagram):
    _, (nl, _, _) = diagram
    assert callable(nl.updfcn) and callable(nl.outfcn)
    x, u = np.array([0.5, -1.0]), np.array([1.0, 2.0, 3.0])
    assert_allclose(nl.updfcn(0.0, x, u, nl.params), nl.dynamics(0.0, x, u), rtol=0, atol=0)
    assert_allclose(nl.outfcn(0.0, x, u, nl.params), nl.output(0.0, x, u), rtol=0, atol=0)
    # A block built without an output function outputs its state: flatten relies on it.
    plain = ct.nlsys(lambda t, x, u, params: -x, None, inputs=1, states=2, name="plain")
    assert plain.outfcn is None
    assert_allclose(plain.output(0, [1.0, 2.0], [0.0]), [1.0, 2.0], rtol=0, atol=0)


@pytest.mark.parametrize("kwargs", [{}, {"exogenous": ("reference", "disturbance")}])
def test_a_loop_built_from_its_wiring_is_the_interconnect_of_its_blocks(kwargs):
    # A Loop is built from its own resolved wiring, not by control.interconnect: it must be
    # the same diagram python-control would make of its blocks (matrices, labels, layout).
    from ftcblocks.paper import paper_loop

    loop = paper_loop("paper", **kwargs)
    ref = ct.interconnect(
        list(loop.info.blocks.values()), inputs=list(loop.input_labels),
        outputs=list(loop.output_labels), name=loop.name, dt=loop.dt, check_unused=False,
    )  # fmt: skip
    for attr in ("connect_map", "input_map", "output_map"):
        assert_allclose(getattr(loop, attr), getattr(ref, attr), rtol=0, atol=0)
    for attr in ("input_labels", "output_labels", "state_labels", "syslist_index",
                 "state_offset", "input_offset", "output_offset", "dt"):  # fmt: skip
        assert getattr(loop, attr) == getattr(ref, attr), attr
    assert set(loop.__dict__) - {"info"} == set(ref.__dict__)
    x = np.linspace(-0.1, 0.1, loop.nstates)
    v = np.full(loop.ninputs, 0.01)
    assert_allclose(loop.dynamics(0.0, x, v), ref.dynamics(0.0, x, v), rtol=0, atol=0)
    assert_allclose(loop.output(0.0, x, v), ref.output(0.0, x, v), rtol=0, atol=0)
