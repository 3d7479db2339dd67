"""The simulation engines: one core, the compiled engine, the interpreter.

- :mod:`~ftcblocks.engines.api`: :func:`ftcblocks.simulate`, :func:`ftcblocks.simulate_batch`
  and :func:`ftcblocks.trajectory_frame`, the front every caller uses, and the engines'
  capabilities (:data:`~ftcblocks.engines.api.ENGINE_CAPABILITIES`);
- :mod:`~ftcblocks.engines.core`: what the engines share: checked batch arguments, the
  record plan, :class:`~ftcblocks.engines.core.BatchResult`, solver stepping, one run as a
  :class:`control.TimeResponseData`;
- :mod:`~ftcblocks.engines.compiled`: a diagram of kernels as one fused numba step
  (:mod:`~ftcblocks.engines.codegen` writes it, :mod:`~ftcblocks.engines.cache` keeps it
  on disk), batches in parallel over cores;
- :mod:`~ftcblocks.engines.interpreted`: a diagram with a user's Python block, the blocks'
  own callbacks one run at a time.

Both engines evaluate the blocks in the one order :func:`ftcblocks.flatten.flatten` finds.
"""

