"""The compiled engine: a whole diagram as one fused, numba-compiled step.

For a diagram whose every block declares a kernel (:mod:`ftcblocks.kernels`; state-space
subsystems get a generic one), :func:`compile_diagram` writes one step in the flattener's
evaluation order that calls the blocks' own compiled kernels on one flat signal buffer
(:mod:`~ftcblocks.compiled.codegen`), caches it on disk (:mod:`~ftcblocks.compiled.cache`)
and runs it (:mod:`~ftcblocks.compiled.engine`): sampled diagrams step in compiled code,
batches in parallel over cores (one run per thread at a time, so results do not depend on
the thread count); continuous diagrams run a compiled right-hand side over all runs'
states under SciPy's solver.  A diagram with a block that has no kernel falls back to the
fast engine (:mod:`ftcblocks.fastsim`) with one :class:`CompiledFallbackWarning`.
"""

from .cache import CACHE_ENV, cache_dir
from .compiled import (
    CompiledDiagram,
    CompiledFallbackWarning,
    compilable,
    compile_diagram,
    simulate_batch,
    simulate_compiled,
)

__all__ = [
    "CACHE_ENV",
    "cache_dir",
    "CompiledDiagram",
    "CompiledFallbackWarning",
    "compilable",
    "compile_diagram",
    "simulate_batch",
    "simulate_compiled",
]
