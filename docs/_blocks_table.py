"""Write the table of every block's signals and parameters from the blocks themselves."""

from __future__ import annotations

from pathlib import Path


def _blocks():
    from ftcblocks.blocks.controllers import backstepping_controller, ppb_controller
    from ftcblocks.blocks.faults import actuator_fault
    from ftcblocks.blocks.monitor import tracking_monitor
    from ftcblocks.blocks.observers import learning_observer
    from ftcblocks.blocks.plant import attitude_plant
    from ftcblocks.blocks.sources import disturbance_source, reference_source
    from ftcblocks.blocks.actuators import actuator_lag, rate_limiter, saturation, transport_delay
    from ftcblocks.blocks.rigid_body import rigid_body_plant
    from ftcblocks.blocks.sensors import measurement_delay, quantizer, sensor_noise

    return [
        ("attitude_plant", "ftcblocks.blocks.plant.attitude_plant", attitude_plant()),
        ("actuator_fault", "ftcblocks.blocks.faults.actuator_fault", actuator_fault()),
        ("learning_observer (sampled)", "ftcblocks.blocks.observers.learning_observer",
         learning_observer(timebase="sampled", h=1e-3)),
        ("learning_observer (continuous)", "ftcblocks.blocks.observers.learning_observer",
         learning_observer(timebase="continuous")),
        ("ppb_controller", "ftcblocks.blocks.controllers.ppb_controller", ppb_controller()),
        ("backstepping_controller", "ftcblocks.blocks.controllers.backstepping_controller",
         backstepping_controller()),
        ("reference_source", "ftcblocks.blocks.sources.reference_source", reference_source()),
        ("disturbance_source", "ftcblocks.blocks.sources.disturbance_source", disturbance_source()),
        ("tracking_monitor", "ftcblocks.blocks.monitor.tracking_monitor", tracking_monitor()),
        ("rigid_body_plant", "ftcblocks.blocks.rigid_body.rigid_body_plant", rigid_body_plant()),
        ("actuator_lag", "ftcblocks.blocks.actuators.actuator_lag", actuator_lag(0.02)),
        ("rate_limiter", "ftcblocks.blocks.actuators.rate_limiter", rate_limiter(10.0)),
        ("saturation", "ftcblocks.blocks.actuators.saturation", saturation(-5.0, 5.0)),
        ("transport_delay", "ftcblocks.blocks.actuators.transport_delay", transport_delay(steps=2)),
        ("sensor_noise", "ftcblocks.blocks.sensors.sensor_noise", sensor_noise(sigma=1e-3)),
        ("quantizer", "ftcblocks.blocks.sensors.quantizer", quantizer(1e-3)),
        ("measurement_delay", "ftcblocks.blocks.sensors.measurement_delay", measurement_delay(steps=2)),
    ]


def _bases(labels):
    """Compress ``x[0], x[1], x[2]`` into ``x[0..2]``."""
    out, seen = [], {}
    for lab in labels:
        base = lab.split("[")[0]
        seen.setdefault(base, []).append(lab)
    for base, labs in seen.items():
        out.append(f"``{base}[0..{len(labs) - 1}]``" if len(labs) > 1 or "[" in labs[0]
                   else f"``{base}``")
    return ", ".join(out) or "(none)"


def write(path: Path) -> None:
    """Write the list-table to ``path``."""
    lines = [".. list-table:: Signals and parameters of every block (generated from the "
             "blocks)", "   :header-rows: 1", "   :widths: 18 22 22 10 28", "",
             "   * - Block", "     - Inputs", "     - Outputs", "     - States",
             "     - Parameter keys"]
    for title, target, sys in _blocks():
        kern = getattr(sys, "kernel", None)
        keys = list(dict.fromkeys(kern.layout.keys)) if kern is not None else list(sys.params)
        params = ", ".join(f"``{k}``" for k in keys) or "(none)"
        lines += [f"   * - :func:`{title} <{target}>`", f"     - {_bases(sys.input_labels)}",
                  f"     - {_bases(sys.output_labels)}", f"     - {sys.nstates}",
                  f"     - {params}"]
    Path(path).write_text("\n".join(lines) + "\n")
