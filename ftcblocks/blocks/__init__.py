"""The library's blocks: each module builds python-control blocks whose math is a kernel.

Truth models (:mod:`~ftcblocks.blocks.plant`, :mod:`~ftcblocks.blocks.rigid_body`) and the
nominal model in control-affine form (:mod:`~ftcblocks.blocks.affine_model`); the actuator
chain (:mod:`~ftcblocks.blocks.faults`, :mod:`~ftcblocks.blocks.actuators`) and sensors
(:mod:`~ftcblocks.blocks.sensors`); sources (:mod:`~ftcblocks.blocks.sources`); the
learning observers (:mod:`~ftcblocks.blocks.observers`), the controllers
(:mod:`~ftcblocks.blocks.controllers`) with their prescribed bound
(:mod:`~ftcblocks.blocks.performance`) and its monitor (:mod:`~ftcblocks.blocks.monitor`);
fault diagnosis and reallocation (:mod:`~ftcblocks.blocks.diagnosis`).  Their former paths
(``ftcblocks.plant``, ...) still import, with a DeprecationWarning, for one release.
"""
