"""The kernel contract: a block's math written once, as compiled functions on flat arrays.

Every library block declares a :class:`Kernel` (Simulink's S-function split, in numba's
subset):

- its sizes (states, inputs, outputs);
- a :class:`ParamLayout`: the python-control parameter keys it reads, each with a shape,
  packed in that order into one float64 vector ``p``.  An entry may fall back to another
  key (a controller's nominal ``model.J`` reads ``plant.J`` unless ``model.J`` is given), be
  derived from other entries at packing time (J⁺ from J), or be a build-time constant (the
  step h, a delay's length) that is not a parameter at all.  A block declares it once, at
  module level, as a :class:`LayoutTemplate`, and its kernels read their offsets from the
  template as module constants (older blocks still write a :class:`ParamLayout` and their
  offsets by hand: both are accepted);
- up to three kernel functions, compiled by :func:`kernel` at module level::

      output(t, x, u, p, y, info) -> int       # y[:] = outputs at (t, x, u)
      update(t, x, u, p, xn, info) -> int      # xn[:] = next state (sampled blocks)
      derivative(t, x, u, p, dx, info) -> int  # dx[:] = dx/dt (continuous blocks)

  writing into preallocated arrays and returning a status code: :data:`OK`, or
  :data:`BOUND_LOST` / :data:`DIVERGED` with ``info[0]`` = the offending index (axis or
  state), ``info[1]`` = its value, ``info[2]`` = the edge or limit it crossed;
- which outputs depend directly on which inputs (``feedthrough``);
- optionally its initial state from the loop's named initial conditions
  (``initial_state``: :class:`SignalState`, :class:`ConstantState`).

A sampled block whose physics is a derivative kernel steps it with :func:`rk4_update`
rather than writing an integrator.

:func:`kernel_system` turns a Kernel into a python-control block (:class:`KernelBlock`)
whose callbacks call the same compiled functions, so the python-control path, the batched
path and the compiled diagram share one implementation.  Messages are made in Python from
the status (:meth:`Kernel.error`), never inside compiled code.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import control as ct
import numba
import numpy as np
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .errors import BoundViolationError, SimulationDivergedError, SimulationError

__all__ = [
    "OK",
    "BOUND_LOST",
    "DIVERGED",
    "INFO_SIZE",
    "kernel",
    "inline_kernel",
    "BUILD",
    "Param",
    "ParamLayout",
    "LayoutTemplate",
    "SignalState",
    "ConstantState",
    "rk4_update",
    "RK4_STACK_STATES",
    "Kernel",
    "KernelBlock",
    "kernel_system",
    "kernel_of",
    "state_space_kernel",
    "ss_output",
    "ss_step",
]

#: Status codes a kernel returns.
OK, BOUND_LOST, DIVERGED = 0, 1, 2
#: Length of the ``info`` array a kernel may fill when it returns a non-OK status.
INFO_SIZE = 3


def kernel(fn: Callable) -> Callable:
    """Compile a kernel (or a helper kernels call) with numba, cached on disk.

    Parameters
    ----------
    fn : callable
        A module-level function in numba's nopython subset.
    """
    return numba.njit(cache=True, nogil=True)(fn)


def inline_kernel(fn: Callable) -> Callable:
    """Compile a helper that kernels call as :func:`kernel` does, inlined into its callers.

    A kernel whose body still calls another compiled function keeps the reference counts
    of its array arguments (atomic operations at every call, which dominate small per-step
    kernels); inlined helpers leave only arithmetic, so numba prunes them.

    Parameters
    ----------
    fn : callable
        A module-level function in numba's nopython subset.
    """
    return numba.njit(cache=True, nogil=True, inline="always")(fn)


@dataclass(frozen=True)
class Param:
    """One entry of a block's parameter vector.

    Parameters
    ----------
    key : str
        Key in python-control's parameter dict (``'plant.J'``); for a constant or a derived
        entry, a label.
    shape : tuple of int
        Shape of the value (``()`` scalar, ``(3,)``, ``(3, m)``); packed in C order.
    fallback : str, optional
        Key read when ``key`` is absent (``'model.k'`` falls back to ``'plant.k'``).
    derive : callable, optional
        ``derive(values) -> array``: computed at packing time from the entries before it
        (``values`` maps their keys to arrays).  Not read from the parameter dict.
    constant : array_like, optional
        A build-time value (a step, a delay length): not a parameter, never overridden.
    check : callable, optional
        ``check(value, key) -> array``: validates (and may normalise) a value read from the
        dict, raising :class:`ValueError` that says what is wrong.
    default : array_like, optional
        Used when neither ``key`` nor ``fallback`` is in the dict: a block that reads another
        block's key (the observer reading ``plant.J``) keeps it out of its own defaults, so
        that in a diagram the owner's value is the one every block sees.
    """

    key: str
    shape: tuple = ()
    fallback: str | None = None
    derive: Callable | None = None
    constant: object = None
    check: Callable | None = None
    default: object = None

    @property
    def size(self) -> int:
        """Number of floats the entry takes in ``p``."""
        if any(isinstance(d, str) for d in self.shape):
            raise ValueError(
                f"entry {self.key!r} has a size named {self.shape}: build the layout from its "
                "LayoutTemplate with that size given"
            )
        return int(np.prod(self.shape, dtype=int))

    @property
    def is_parameter(self) -> bool:
        """Whether the entry is read from the parameter dict."""
        return self.derive is None and self.constant is None


class ParamLayout:
    """The packing of a block's parameters into one float64 vector.

    Parameters
    ----------
    params : sequence of Param
        Entries in the order they appear in ``p``.
    """

    def __init__(self, params: Sequence[Param]):
        self.params = tuple(params)
        keys = [p.key for p in self.params]
        if len(set(keys)) != len(keys):
            raise ValueError(f"duplicate keys in a parameter layout: {keys}")
        self.offsets = {}
        offset = 0
        for p in self.params:
            self.offsets[p.key] = slice(offset, offset + p.size)
            offset += p.size
        self.size = offset

    @property
    def keys(self) -> list[str]:
        """Keys read from the parameter dict (with their fallbacks: both may be given)."""
        out = []
        for p in self.params:
            if p.is_parameter:
                out.append(p.key)
                if p.fallback:
                    out.append(p.fallback)
        return out

    def resolve(self, values: Mapping) -> dict:
        """Every entry's value as a float array of its shape, validated.

        Parameters
        ----------
        values : mapping
            python-control's parameter dict (one run's values).
        """
        out = {}
        for p in self.params:
            source = p.key  # the key a bad value is reported under
            if p.constant is not None:
                val = p.constant
            elif p.derive is not None:
                val = p.derive(out)
            elif p.key in values:
                val = values[p.key]
            elif p.fallback is not None and p.fallback in values:
                val, source = values[p.fallback], p.fallback
            elif p.default is not None:
                val = p.default
            else:
                wanted = p.key + (f" (or {p.fallback})" if p.fallback else "")
                raise ValueError(f"parameter {wanted} is missing")
            if p.check is not None and p.is_parameter:
                val = p.check(val, source)
            arr = np.asarray(val, dtype=float)
            if arr.shape != p.shape:
                if arr.size == 1 and p.shape in ((), (1,)):
                    arr = arr.reshape(p.shape)
                elif arr.ndim == 0 and len(p.shape) == 1:
                    # A scalar for a per-axis entry means the same value on every axis.
                    arr = np.full(p.shape, float(arr))
                else:
                    raise ValueError(
                        f"parameter {p.key} must have shape {p.shape}; got shape {arr.shape}"
                    )
            out[p.key] = arr
        return out

    def pack(self, values: Mapping) -> np.ndarray:
        """One run's parameter vector ``p``.

        Parameters
        ----------
        values : mapping
            python-control's parameter dict.
        """
        resolved = self.resolve(values)
        p = np.empty(self.size)
        for entry in self.params:
            p[self.offsets[entry.key]] = resolved[entry.key].reshape(-1)
        return p

    def unpack(self, p: np.ndarray) -> dict:
        """The entries of a packed vector, by key, in their shapes.

        Parameters
        ----------
        p : ndarray, shape (size,)
            A vector made by :meth:`pack`.
        """
        return {e.key: np.asarray(p[self.offsets[e.key]]).reshape(e.shape) for e in self.params}


    def offset(self, key: str) -> int:
        """Index in ``p`` where entry ``key`` starts.

        Parameters
        ----------
        key : str
            An entry's key.
        """
        if key not in self.offsets:
            raise ValueError(
                f"no entry {key!r} in this layout; its entries are {list(self.offsets)}"
            )
        return self.offsets[key].start


class _BuildTime:
    """The marker of a template constant whose value the block's builder gives."""

    def __repr__(self):
        return "BUILD"

    def __reduce__(self):
        return "BUILD"


#: ``Param(key, constant=BUILD)`` in a :class:`LayoutTemplate`: a build-time constant (the
#: step h, a sub-step count) whose value :meth:`LayoutTemplate.build` receives.
BUILD = _BuildTime()


class _Relative:
    """A template entry's ``derive`` called with the entries by their template keys."""

    def __init__(self, fn: Callable, keys: Mapping[str, str]):
        self.fn, self.keys = fn, dict(keys)

    def __call__(self, values: Mapping) -> np.ndarray:
        return self.fn({rel: values[full] for rel, full in self.keys.items() if full in values})


class LayoutTemplate:
    """A block's parameter layout, declared once at module level, read by its kernels.

    The entries are written with keys relative to the block (``'k'``, ``'J'``); shapes may
    name a size known only when the block is built (``(3, 'm')`` for m thrusters), and
    build-time constants are marked ``constant=BUILD``.  Kernels take their offsets from the
    template as module constants::

        PARAMS = LayoutTemplate([Param("k", (3,)), Param("h", constant=BUILD),
                                 Param("J", (3, "m"))])
        _K, _H, _J = PARAMS.offset("k"), PARAMS.offset("h"), PARAMS.offset("J")

    and the builder makes the block's :class:`ParamLayout` from the same template
    (``PARAMS.build(name, sizes={"m": m}, constants={"h": h})``), so the offsets a kernel
    reads are the ones the layout packs: there is no second copy to keep in step.  Entries
    after one with a named size start at an offset that depends on it
    (:meth:`affine`); placing named-size entries last keeps every offset a constant.

    Parameters
    ----------
    params : sequence of Param
        Entries in the order they appear in ``p``; keys relative to the block.  Parameter
        and derived entries become ``name + '.' + key`` in the built layout, constants keep
        their key (a label).  A ``derive`` receives the entries before it by these keys.
    """

    def __init__(self, params: Sequence[Param]):
        self.params = tuple(params)
        keys = [p.key for p in self.params]
        if len(set(keys)) != len(keys):
            raise ValueError(f"duplicate keys in a parameter layout: {keys}")
        self._affine: dict[str, tuple[int, dict]] = {}
        const, per = 0, {}
        for p in self.params:
            self._affine[p.key] = (const, dict(per))
            fixed = 1
            named = []
            for d in p.shape:
                if isinstance(d, str):
                    named.append(d)
                else:
                    fixed *= int(d)
            if not named:
                const += fixed
            elif len(named) == 1:
                per[named[0]] = per.get(named[0], 0) + fixed
            else:
                raise ValueError(
                    f"entry {p.key!r}: at most one named size per shape; got {p.shape}"
                )

    @property
    def size_names(self) -> tuple[str, ...]:
        """The named sizes the shapes use."""
        return tuple(dict.fromkeys(d for p in self.params for d in p.shape if isinstance(d, str)))

    def affine(self, key: str) -> tuple[int, dict]:
        """Start of entry ``key`` as ``(constant, {size name: coefficient})``.

        Parameters
        ----------
        key : str
            A template key.
        """
        if key not in self._affine:
            raise ValueError(
                f"no entry {key!r} in this template; its entries are {list(self._affine)}"
            )
        const, per = self._affine[key]
        return const, dict(per)

    def offset(self, key: str) -> int:
        """Start of entry ``key`` in ``p``, a constant for the kernels to read.

        Parameters
        ----------
        key : str
            A template key.

        Raises
        ------
        ValueError
            If the start depends on a named size (an entry after a named-size one).
        """
        const, per = self.affine(key)
        if per:
            raise ValueError(
                f"entry {key!r} starts after entries sized by {sorted(per)}: its offset is not "
                "a constant; place named-size entries last, or read affine()"
            )
        return const

    def linear_offset(self, key: str, size: str, *more: str) -> tuple[int, ...]:
        """Start of entry ``key`` as ``(a, b)``: it starts at ``a + b * size`` in ``p``.

        For layouts of per-channel entries (n values each): a kernel computes the start
        from n (``u.size``) and these two generated constants.  With more sizes named
        (``linear_offset(key, 's', 'm')``) it is ``(a, b_s, b_m)``: the start is
        ``a + b_s * s + b_m * m``.

        Parameters
        ----------
        key : str
            A template key.
        size : str
            The named size the offset may depend on.
        *more : str
            Further named sizes it may depend on.
        """
        const, per = self.affine(key)
        sizes = (size, *more)
        other = sorted(set(per) - set(sizes))
        if other:
            raise ValueError(
                f"entry {key!r} starts after entries sized by {other}, not {list(sizes)}"
            )
        return (const, *(per.get(s, 0) for s in sizes))

    def build(self, name: str, *, sizes: Mapping | None = None,
              constants: Mapping | None = None, checks: Mapping | None = None,
              defaults: Mapping | None = None) -> ParamLayout:  # fmt: skip
        """The :class:`ParamLayout` of one block.

        Parameters
        ----------
        name : str
            Block name: parameter keys become ``name + '.' + key``; a template key with a dot
            (``'plant.J'``, another block's parameter) is kept as it is.
        sizes : mapping, optional
            Value of every named size (``{'m': 4}``).
        constants : mapping, optional
            Value of every ``constant=BUILD`` entry, by key.
        checks : mapping, optional
            Template key → check replacing the template's for this block.
        defaults : mapping, optional
            Template key → value used when the key is absent (a block reading another
            block's parameter, used alone).
        """
        sizes, constants = dict(sizes or {}), dict(constants or {})
        checks, defaults = dict(checks or {}), dict(defaults or {})
        unknown = sorted((set(checks) | set(defaults)) - {p.key for p in self.params})
        if unknown:
            raise ValueError(f"{name}: checks or defaults given for keys {unknown} not in it")
        missing = [n for n in self.size_names if n not in sizes]
        unknown = sorted(set(sizes) - set(self.size_names))
        if missing or unknown:
            raise ValueError(
                f"{name}: the layout needs sizes {list(self.size_names)}; missing {missing}, "
                f"unknown {unknown}"
            )
        wanted = [p.key for p in self.params if p.constant is BUILD]
        missing = [k for k in wanted if k not in constants]
        unknown = sorted(set(constants) - set(wanted))
        if missing or unknown:
            raise ValueError(
                f"{name}: the layout's build-time constants are {wanted}; missing {missing}, "
                f"unknown {unknown}"
            )
        full = {p.key: p.key if p.constant is not None or "." in p.key else f"{name}.{p.key}"
                for p in self.params}  # fmt: skip
        entries = []
        for p in self.params:
            shape = tuple(sizes[d] if isinstance(d, str) else int(d) for d in p.shape)
            changes = dict(key=full[p.key], shape=shape)
            if p.constant is BUILD:
                changes["constant"] = constants[p.key]
            if p.derive is not None:
                changes["derive"] = _Relative(p.derive, full)
            if p.key in checks:
                changes["check"] = checks[p.key]
            if p.key in defaults:
                changes["default"] = defaults[p.key]
            entries.append(Param(**{**p.__dict__, **changes}))
        layout = ParamLayout(entries)
        for p in self.params:
            const, per = self._affine[p.key]
            start = const + sum(c * sizes[n] for n, c in per.items())
            if layout.offset(full[p.key]) != start:  # an invariant of the two packings
                raise AssertionError(f"{name}: template and layout disagree on {p.key!r}")
        return layout


def _bound_error(name: str, t: float, info: np.ndarray, run: int | None) -> SimulationError:
    axis, err, edge = int(info[0]), float(info[1]), float(info[2])
    # The run is data on the error (str() appends it), never formatted in here.
    return BoundViolationError(
        f"{name}: the tracking error left the prescribed bound at t = {t:.6g} s on axis "
        f"{axis}: e = {err:.6g} rad, bound edge {edge:.6g} rad, beyond it by "
        f"{abs(err) - abs(edge):.3g} rad",
        time=t,
        axis=axis,
        error=err,
        bound=edge,
        run=run,
    )


def _diverged_error(name: str, t: float, info: np.ndarray, run: int | None) -> SimulationError:
    index, value, limit = int(info[0]), float(info[1]), float(info[2])
    return SimulationDivergedError(
        f"{name}: state {index} diverged at t = {t:.6g} s (value {value!r}, limit {limit:g})",
        time=t,
        axis=index,
        run=run,
    )


@dataclass(frozen=True)
class Kernel:
    """What a block declares to the engines.

    Parameters
    ----------
    name : str
        Block name (used in messages).
    nstates, ninputs, noutputs : int
        Sizes.
    layout : ParamLayout
        Its parameter vector.
    output : callable
        Compiled ``output(t, x, u, p, y, info) -> int``.
    update : callable, optional
        Compiled ``update(t, x, u, p, xn, info) -> int`` (sampled blocks).
    derivative : callable, optional
        Compiled ``derivative(t, x, u, p, dx, info) -> int`` (continuous blocks).
    feedthrough : ndarray of bool, shape (noutputs, ninputs)
        Which outputs depend directly on which inputs.
    initial_state : callable, optional
        ``initial_state(conditions) -> x0``: the block's initial state from named initial
        conditions of the loop (``{'chi1': ..., 'chi2': ...}``), e.g. a :class:`SignalState`;
        :meth:`~ftcblocks.loop.Loop.initial_state` calls it.  Without it the block starts at
        zero.
    """

    name: str
    nstates: int
    ninputs: int
    noutputs: int
    layout: ParamLayout
    output: Callable
    update: Callable | None = None
    derivative: Callable | None = None
    feedthrough: np.ndarray = field(default=None)
    initial_state: Callable | None = None

    def __post_init__(self):
        if self.update is not None and self.derivative is not None:
            raise ValueError("a kernel is either sampled (update) or continuous (derivative)")
        ft = self.feedthrough
        ft = np.ones((self.noutputs, self.ninputs), bool) if ft is None else np.asarray(ft, bool)
        if ft.shape != (self.noutputs, self.ninputs):
            raise ValueError(
                f"feedthrough must have shape ({self.noutputs}, {self.ninputs}); got {ft.shape}"
            )
        object.__setattr__(self, "feedthrough", ft)

    @property
    def state_function(self) -> Callable | None:
        """``update`` or ``derivative``, whichever the block has."""
        return self.update if self.update is not None else self.derivative

    def error(self, code: int, t: float, info: np.ndarray, run: int | None = None):
        """The exception a non-OK status stands for.

        Parameters
        ----------
        code : int
            :data:`BOUND_LOST` or :data:`DIVERGED`.
        t : float
            Time [s].
        info : ndarray, shape (INFO_SIZE,)
            Index, value and edge filled by the kernel.
        run : int, optional
            Run index in a batch.
        """
        if code == BOUND_LOST:
            return _bound_error(self.name, t, info, run)
        if code == DIVERGED:
            return _diverged_error(self.name, t, info, run)
        return SimulationError(
            f"{self.name}: kernel status {code} at t = {t:.6g} s", time=t, axis=-1, run=run
        )

    def __reduce__(self):
        # The compiled functions travel by name (module and function), so that an
        # unpickled kernel holds the very module-level functions the compiled engine
        # imports, not copies that it would refuse.
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key, value in values.items():
            if hasattr(value, "py_func"):
                values[key] = _FunctionByName(value)
        return (_rebuild_kernel, (values,))


def _rebuild_kernel(values: dict) -> Kernel:
    return Kernel(**values)


class _FunctionByName:
    """Pickles a module-level function as a reference (importable by module and name)."""

    def __init__(self, fn):
        self.fn = fn

    def __reduce__(self):
        module, name = getattr(self.fn, "__module__", None), getattr(self.fn, "__name__", None)
        try:
            found = getattr(importlib.import_module(module), name, None)
        except (ImportError, TypeError, ValueError):
            found = None
        if found is not self.fn:
            return (_identity, (self.fn,))  # not importable by name: numba's own pickling
        return (_import_function, (module, name))


def _identity(value):
    return value


def _import_function(module: str, name: str):
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class SignalState:
    """An initial state made of named initial conditions, then zeros.

    ``SignalState((("chi1", 3), ("chi2", 3)))`` is the plant's: its state is (χ₁, χ₂).
    ``SignalState((("chi2", 3),), nstates=n)`` starts the first three states at χ₂(0) and
    the other n − 3 at zero.

    Parameters
    ----------
    parts : tuple of (str, int)
        Condition name and its length, in the order they fill the state.
    nstates : int, optional
        Length of the state (default: the sum of the parts).
    """

    parts: tuple
    nstates: int | None = None

    def __call__(self, conditions: Mapping) -> np.ndarray:
        """The initial state from ``conditions`` (name → array).

        Parameters
        ----------
        conditions : mapping
            Initial values by name; every part's name must be present.
        """
        values = []
        for name, n in self.parts:
            if name not in conditions:
                raise ValueError(
                    f"this block's initial state needs the initial {name!r} ({n} values); "
                    f"given: {sorted(conditions)}"
                )
            arr = np.asarray(conditions[name], dtype=float)
            arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise ValueError(f"initial {name!r} must be {n} finite values; got {arr!r}")
            values.append(arr)
        x0 = np.concatenate(values) if values else np.zeros(0)
        total = x0.size if self.nstates is None else self.nstates
        return np.concatenate([x0, np.zeros(total - x0.size)])


@dataclass(frozen=True)
class ConstantState:
    """An initial state fixed when the block is built (a wheel's initial momentum).

    Parameters
    ----------
    values : array_like
        The state.
    """

    values: tuple

    def __call__(self, conditions: Mapping) -> np.ndarray:
        """The state (the loop's conditions are not read).

        Parameters
        ----------
        conditions : mapping
            Ignored.
        """
        return np.array(self.values, dtype=float)


#: States up to which :func:`rk4_update` keeps its stages on the stack (none allocated per
#: step); a larger block's stages are allocated at each call.
RK4_STACK_STATES = 16


@intrinsic
def _stack_scratch(typingctx, size):
    # A float64 array of a literal size on the stack of the function it is inlined into
    # (allocated once at its entry, freed at its return): a step's scratch without a heap
    # allocation.  The array owns no memory (no meminfo): it must not outlive the call.
    if not isinstance(size, types.IntegerLiteral):
        return None
    n = size.literal_value
    arrty = types.Array(types.float64, 1, "C")

    def codegen(context, builder, sig, args):
        item = context.get_data_type(types.float64)
        count = context.get_constant(types.intp, n)
        data = cgutils.alloca_once(builder, item, size=count)
        ary = context.make_array(arrty)(context, builder)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(item))
        context.populate_array(ary, data=data, shape=cgutils.pack_array(builder, [count]),
                               strides=cgutils.pack_array(builder, [itemsize]),
                               itemsize=itemsize, meminfo=None)  # fmt: skip
        return ary._getvalue()

    return arrty(size), codegen


@inline_kernel
def rk4_update(derivative, t, x, u, p, xn, info, h, substeps):
    """``xn`` = ``x`` advanced over ``h`` by classical RK4 on ``derivative`` (inputs held).

    The sampled update of a block whose physics is a derivative kernel: the block's update
    kernel is one line, ``return rk4_update(my_derivative, t, x, u, p, xn, info, h, n)``,
    with ``h`` and the sub-step count read from its layout.  A non-OK status of any stage
    stops the step and is returned.  For up to :data:`RK4_STACK_STATES` states the stages
    live on the stack: a step allocates nothing.

    Parameters
    ----------
    derivative : kernel
        ``derivative(t, x, u, p, dx, info) -> int`` of the block.
    t : float
        Time at the start of the step [s].
    x, u, p : ndarray
        State, held input and parameter vector.
    xn : ndarray
        Written with the state at t + h.
    info : ndarray, shape (INFO_SIZE,)
        Filled by a failing stage.
    h : float
        Step [s].
    substeps : int
        Number of RK4 sub-steps of h / substeps.
    """
    n = x.size
    if n <= 16:  # RK4_STACK_STATES (a literal: the stack array's size is fixed at compile time)
        work = _stack_scratch(80)
    else:
        work = np.empty(5 * n)
    k1, k2, k3, k4, tmp = work[0:n], work[n:2 * n], work[2 * n:3 * n], work[3 * n:4 * n], \
        work[4 * n:5 * n]  # fmt: skip
    for i in range(n):
        xn[i] = x[i]
    dt = h / substeps
    for s in range(substeps):
        ts = t + s * dt
        code = derivative(ts, xn, u, p, k1, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + 0.5 * dt * k1[i]
        code = derivative(ts + 0.5 * dt, tmp, u, p, k2, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + 0.5 * dt * k2[i]
        code = derivative(ts + 0.5 * dt, tmp, u, p, k3, info)
        if code != OK:
            return code
        for i in range(n):
            tmp[i] = xn[i] + dt * k3[i]
        code = derivative(ts + dt, tmp, u, p, k4, info)
        if code != OK:
            return code
        for i in range(n):
            xn[i] = xn[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i])
    return OK


class _Packer:
    """Packs a parameter dict, reusing the last vector while its values are the same objects.

    python-control hands each block a fresh dict at every evaluation, holding the same
    value objects: comparing identities keeps the python-control path from repacking (and
    revalidating) every call.
    """

    def __init__(self, layout: ParamLayout):
        self.layout = layout
        self.keys = layout.keys
        self._values: tuple | None = None
        self._packed: np.ndarray | None = None

    def __call__(self, params: Mapping) -> np.ndarray:
        values = tuple(params.get(k) for k in self.keys)
        if self._values is not None and all(
            a is b for a, b in zip(values, self._values, strict=True)
        ):
            return self._packed
        packed = self.layout.pack(params)
        self._values, self._packed = values, packed
        return packed


class _KernelCallback:
    """A block callback ``(t, x, u, params)`` that calls one kernel function.

    A class, not a closure, so that a block (and a loop of them) pickles with the standard
    library: process pools and Dask send loops to their workers.

    Parameters
    ----------
    kernel : Kernel
        The block's math.
    role : {'output', 'state'}
        Which function: the output, or the update / derivative.
    """

    def __init__(self, kernel: Kernel, role: str):
        self.kernel = kernel
        self.role = role
        self.packer = _Packer(kernel.layout)

    def __call__(self, t, x, u, params):
        kernel = self.kernel
        if self.role == "output":
            fn, n = kernel.output, kernel.noutputs
        else:
            fn, n = kernel.state_function, kernel.nstates
        out = np.empty(n)
        info = np.zeros(INFO_SIZE)
        code = fn(float(t), np.ascontiguousarray(x, dtype=float),
                  np.ascontiguousarray(u, dtype=float), self.packer(params), out, info)  # fmt: skip
        if code:
            raise kernel.error(code, t, info)
        return out


class KernelBlock(ct.NonlinearIOSystem):
    """A python-control block whose callbacks call its :class:`Kernel`.

    Parameters
    ----------
    kernel : Kernel
        The block's math.
    **kwargs
        Passed to :class:`control.NonlinearIOSystem` (``inputs``, ``outputs``, ``states``,
        ``params``, ``name``, ``dt``).
    """

    def __init__(self, kernel: Kernel, **kwargs):
        self.kernel = kernel
        # (python-control's own stand-in for a stateless block is a lambda: not picklable)
        updfcn = _no_state
        if kernel.state_function is not None:
            updfcn = _KernelCallback(kernel, "state")
        else:
            kwargs.setdefault("states", 0)
        super().__init__(updfcn, _KernelCallback(kernel, "output"), **kwargs)


def _no_state(t, x, u, params):
    return np.zeros(0)


def kernel_system(
    kernel: Kernel,
    *,
    inputs: Sequence[str],
    outputs: Sequence[str],
    states: Sequence[str] | None = None,
    params: dict | None = None,
    dt: float | None = None,
) -> KernelBlock:
    """A python-control block (:class:`KernelBlock`) from a kernel.

    Parameters
    ----------
    kernel : Kernel
        The block's math; its name becomes the block's name.
    inputs, outputs : sequence of str
        Signal names (lengths must match the kernel's sizes).
    states : sequence of str, optional
        State names (``nstates`` of them).
    params : dict, optional
        Default parameter values (every key the layout reads without a fallback).
    dt : float, optional
        python-control timebase: 0 continuous, h for a sampled block, None (the default)
        for a stateless block that adopts its neighbours' timebase (see
        :func:`~ftcblocks.validation.static_timebase`).  A continuous kernel needs 0.
    """
    if len(inputs) != kernel.ninputs or len(outputs) != kernel.noutputs:
        raise ValueError(
            f"{kernel.name}: {len(inputs)} inputs / {len(outputs)} outputs named, kernel has "
            f"{kernel.ninputs} / {kernel.noutputs}"
        )
    if kernel.update is not None and not dt:
        raise ValueError(f"{kernel.name}: a sampled kernel (update) needs dt = h > 0")
    if kernel.derivative is not None and dt != 0:
        raise ValueError(
            f"{kernel.name}: a continuous kernel (derivative) needs dt = 0; got dt = {dt!r}"
        )
    if dt is None and kernel.nstates:
        raise ValueError(
            f"{kernel.name}: a block with states needs a timebase (dt = 0 continuous, h > 0 "
            "sampled); dt = None is for stateless blocks"
        )
    params = dict(params or {})
    kernel.layout.pack(params)  # every default present and valid before any run
    kwargs = dict(inputs=list(inputs), outputs=list(outputs), params=params, name=kernel.name)
    if kernel.nstates:
        kwargs["states"] = list(states) if states is not None else kernel.nstates
    kwargs["dt"] = dt  # None: timebase-free (python-control's "any timebase")
    return KernelBlock(kernel, **kwargs)


def kernel_of(sys) -> Kernel | None:
    """The kernel of a block, or None for a block without one (a user's Python block).

    Parameters
    ----------
    sys : InputOutputSystem
        A block.
    """
    return getattr(sys, "kernel", None) if isinstance(sys, KernelBlock) else None


# A generic linear block (a python-control StateSpace subsystem: ``ss``, a summing
# junction): p = [A, B, C, D] flattened in C order, sizes read from x, u, y.


@kernel
def _ss_affine(M, N, x, u, out):
    # out = M x + N u, with M (rows, nx) and N (rows, nu) read row-major from flat views.
    nx, nu = x.size, u.size
    for i in range(out.size):
        acc = 0.0
        for j in range(nx):
            acc += M[i * nx + j] * x[j]
        for j in range(nu):
            acc += N[i * nu + j] * u[j]
        out[i] = acc


@kernel
def ss_output(t, x, u, p, y, info):
    """y = C x + D u of a state-space block (p = [A, B, C, D] flattened)."""
    nx, nu, ny = x.size, u.size, y.size
    c0 = nx * nx + nx * nu
    _ss_affine(p[c0 : c0 + ny * nx], p[c0 + ny * nx : c0 + ny * nx + ny * nu], x, u, y)
    return OK


@kernel
def ss_step(t, x, u, p, xn, info):
    """A x + B u: the next state (discrete block) or the derivative (continuous)."""
    nx, nu = x.size, u.size
    _ss_affine(p[0 : nx * nx], p[nx * nx : nx * nx + nx * nu], x, u, xn)
    return OK


def state_space_kernel(sys, *, sampled: bool | None = None, name: str | None = None) -> Kernel:
    """A :class:`Kernel` for a python-control state-space block (A, B, C, D as constants).

    Parameters
    ----------
    sys : control.StateSpace
        The block.
    sampled : bool, optional
        Whether A x + B u is the next state (discrete) or the derivative (continuous);
        from ``sys.dt`` if omitted (the diagram's timebase is the one to give).
    name : str, optional
        Name used in messages (the block's if omitted).
    """
    A, B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (sys.A, sys.B, sys.C, sys.D))
    nx, nu, ny = sys.nstates, sys.ninputs, sys.noutputs
    A, B, C, D = A.reshape(nx, nx), B.reshape(nx, nu), C.reshape(ny, nx), D.reshape(ny, nu)
    layout = ParamLayout(
        [
            Param("A", (nx, nx), constant=A),
            Param("B", (nx, nu), constant=B),
            Param("C", (ny, nx), constant=C),
            Param("D", (ny, nu), constant=D),
        ]
    )
    if sampled is None:
        sampled = sys.dt not in (0, None)
    step = ss_step if nx else None
    return Kernel(
        name or sys.name,
        nx,
        nu,
        ny,
        layout,
        ss_output,
        update=step if sampled else None,
        derivative=None if sampled else step,
        feedthrough=D != 0,
    )
