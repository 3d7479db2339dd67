"""Interactive design: sliders that re-simulate the compiled loop (ipywidgets).

:class:`DesignExplorer` holds the logic and the figure; its sliders are ipywidgets, but
nothing here needs a browser: set a value (``explorer.set(key, value)`` or the slider's
``value``) and the figure's data follow, which is how the tests drive it.

Each slider release (``continuous_update=False``) re-simulates the loop on the compiled
engine with every slider's value as a parameter override and replaces the lines' data:
the tracking error e with its prescribed band (one panel per axis), the lumped disturbance
estimate d̂ against the true d_l, and the commanded thrust u.  Releases closer together
than ``throttle`` seconds are coalesced (the last value wins, drawn once the interval has
passed).  The margins of the current gains (multiloop disk margin of the sampled loop,
:func:`~ftcblocks.tuning.margin.design_margin`) take seconds, so they are computed on a
background thread and shown when ready; the figure never waits for them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["Slider", "DEFAULT_SLIDERS", "DesignExplorer", "png_bytes"]


def png_bytes(rgb: np.ndarray, *, level: int = 1) -> bytes:
    """Encode an RGB image as PNG: no row filter, zlib at a fast level.

    Pillow's encoder chooses a filter per row, which costs several times the compression
    itself; a plot's large flat areas compress well without one.

    Parameters
    ----------
    rgb : ndarray, shape (height, width, 3), uint8
        The pixels.
    level : int, optional
        zlib's compression level, 0-9.
    """
    import struct
    import zlib

    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(
            f"rgb must be a uint8 array of shape (height, width, 3); got {rgb.dtype} {rgb.shape}"
        )
    height, width, _ = rgb.shape
    rows = np.empty((height, 1 + 3 * width), np.uint8)
    rows[:, 0] = 0  # filter type 0 (none) on every row
    rows[:, 1:] = rgb.reshape(height, -1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(tag + data)
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), level))
        + chunk(b"IEND", b"")
    )


@dataclass(frozen=True)
class Slider:
    """One slider: a loop parameter key (whole or one entry) and its range.

    Parameters
    ----------
    key : str
        Loop parameter key, e.g. ``'controller.lambda2'`` or ``'fault.effectiveness[1]'``.
    low, high : float
        Range.
    step : float
        Slider step.
    label : str, optional
        Shown beside the slider (default: the key).
    """

    key: str
    low: float
    high: float
    step: float
    label: str = ""


#: Gains, fault magnitudes and onsets of the paper's loop.
DEFAULT_SLIDERS = (
    Slider("controller.lambda1", 0.1, 3.0, 0.05, "Λ₁"),
    Slider("controller.lambda2", 1.0, 40.0, 0.5, "Λ₂"),
    Slider("controller.nu", 0.0, 3.0, 0.05, "ν"),
    Slider("observer.q", 1.0, 50.0, 0.5, "Q"),
    Slider("observer.l1", 0.0, 0.98, 0.01, "l₁"),
    Slider("observer.l2", 0.0, 30.0, 0.5, "l₂"),
    Slider("observer.l3", 0.0, 30.0, 0.5, "l₃"),
    Slider("fault.effectiveness[0]", 0.0, 1.0, 0.05, "λ₁"),
    Slider("fault.effectiveness[3]", 0.0, 1.0, 0.05, "λ₄"),
    Slider("fault.bias[0]", -5.0, 5.0, 0.1, "Δu₁"),
    Slider("fault.bias[1]", -5.0, 5.0, 0.1, "Δu₂"),
    Slider("fault.onset[0]", 0.0, 10.0, 0.1, "onset₁ [s]"),
    Slider("fault.onset[3]", 0.0, 10.0, 0.1, "onset₄ [s]"),
)


class DesignExplorer:
    """Sliders over loop parameters, a figure of the response, margins of the gains.

    Parameters
    ----------
    loop : Loop, optional
        The loop (default: :func:`~ftcblocks.paper.paper_loop`'s ILO/PPB, sampled).
    t_final : float, optional
        Horizon of each re-simulation [s].
    sliders : sequence of Slider, optional
        What can be moved.
    output_step : float, optional
        Spacing of the plotted samples [s].
    throttle : float, optional
        Shortest interval between two re-simulations [s].
    margins : bool, optional
        Compute the margins of the current gains in the background.
    margin_kwargs : mapping, optional
        Arguments of the steady loop for the margins (``scenario``, ``observer``,
        ``controller``, ``h``); default the paper's ILO/PPB.
    """

    def __init__(
        self,
        loop=None,
        *,
        t_final: float = 10.0,
        sliders: Sequence[Slider] = DEFAULT_SLIDERS,
        output_step: float = 0.01,
        throttle: float = 0.2,
        margins: bool = True,
        margin_kwargs: Mapping | None = None,
    ):
        from .campaigns.dispersions import parse_key
        from .overrides import check_parameter_keys

        if loop is None:
            from .paper import paper_loop

            loop = paper_loop()
        if not (np.isfinite(t_final) and t_final > 0):
            raise ValueError(f"t_final must be a finite number > 0 [s]; got {t_final!r}")
        if not throttle >= 0:
            raise ValueError(f"throttle must be >= 0 [s]; got {throttle!r}")
        self.loop = loop
        self.t_final = float(t_final)
        self.output_step = output_step
        self.throttle = float(throttle)
        self._specs = {s.key: s for s in sliders}
        check_parameter_keys([parse_key(k).base for k in self._specs], loop, source="sliders")
        self._base = {k: np.array(v, float) for k, v in loop.params.items()}
        self.values = {k: self._initial(k) for k in self._specs}
        self._margin_kwargs = dict(margin_kwargs or {})
        self._margins_on = margins
        self._last = -np.inf
        self._timer: threading.Timer | None = None
        self._lock = threading.Lock()
        self.margin_text = "margins: not computed"
        self.updates = 0
        self.full_redraws = 0
        self._html = None
        self._build_figure()
        bases = {name.split("[")[0] for name in self.lines}
        self._signals = [b for b in ("e", "bound_lo", "bound_hi", "u", "dhat", "d_l") if b in bases]
        self._sliders = None
        self.update()

    # ----------------------------------------------------------------- parameters
    def _initial(self, key: str) -> float:
        from .campaigns.dispersions import parse_key

        k = parse_key(key)
        arr = self._base[k.base]
        return float(arr.reshape(-1)[0] if k.index is None else arr[k.index])

    def params(self) -> dict[str, np.ndarray]:
        """The parameter overrides of the current slider values (full keys)."""
        from .campaigns.dispersions import Dispersions

        values = {k: np.asarray(v, float) for k, v in self.values.items()}
        return Dispersions().apply(values, self._base)

    # --------------------------------------------------------------------- figure
    def _build_figure(self, *, text_panel: bool = True) -> None:
        from matplotlib.figure import Figure

        # A fixed layout: a layout engine would measure every label again at each redraw.
        fig = Figure(figsize=(11, 7.5), dpi=80)
        grid = fig.add_gridspec(3, 3, left=0.06, right=0.99, bottom=0.07, top=0.95,
                                wspace=0.25, hspace=0.4)  # fmt: skip
        self.lines: dict[str, object] = {}
        self.axes: dict[str, object] = {}
        for i, name in enumerate(("roll", "pitch", "yaw")):
            ax = fig.add_subplot(grid[0, i])
            (self.lines[f"e[{i}]"],) = ax.plot([], [], color="C0", lw=1.2, label="e")
            (self.lines[f"bound_lo[{i}]"],) = ax.plot([], [], "k--", lw=0.8, label="band")
            (self.lines[f"bound_hi[{i}]"],) = ax.plot([], [], "k--", lw=0.8)
            ax.set_title(f"{name} error e [rad]", fontsize=9)
            self.axes[f"e[{i}]"] = ax
            ax = fig.add_subplot(grid[1, i])
            (self.lines[f"d_l[{i}]"],) = ax.plot([], [], "k-", lw=1.0, label=r"$d_l$ (true)")
            (self.lines[f"dhat[{i}]"],) = ax.plot([], [], "r--", lw=1.0, label=r"$\hat{d}$")
            ax.set_title(f"{name} lumped disturbance", fontsize=9)
            self.axes[f"d[{i}]"] = ax
        self.axes["e[0]"].legend(fontsize=7)
        self.axes["d[0]"].legend(fontsize=7)
        ax = fig.add_subplot(grid[2, :2] if text_panel else grid[2, :])
        m = sum(lab.startswith("u[") for lab in self.loop.output_labels)
        for j in range(m):
            (self.lines[f"u[{j}]"],) = ax.plot([], [], lw=1.0, label=f"u{j + 1}")
        ax.set_title("commanded thrust u", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.legend(fontsize=7, ncol=m)
        self.axes["u"] = ax
        self._text = None
        if text_panel:
            ax = fig.add_subplot(grid[2, 2])
            ax.axis("off")
            self._text = ax.text(0.0, 1.0, "", va="top", family="monospace", fontsize=8)
            self.axes["text"] = ax
        self.figure = fig
        self._background = None
        self._limits_changed = True

    # --------------------------------------------------------------------- update
    def update(self) -> None:
        """Re-simulate with the current values and replace the figure's data."""
        from .engines.api import simulate_batch

        with self._lock:
            self._last = time.monotonic()
            # One run on the batched compiled engine: only the plotted signals are
            # recorded, every output_step (no state history, no TimeResponseData).
            res = simulate_batch(
                self.loop, self.t_final, n_runs=1, params=self.params(),
                signals=self._signals, output_step=self.output_step, progress=False,
            )  # fmt: skip
            t = np.asarray(res.time)
            y = np.asarray(res.outputs[:, :, 0])
            err = res.errors[0]
            status = "held the bound to the end" if err is None else f"stopped: {err}"
            index = {lab: i for i, lab in enumerate(res.output_labels)}
            for name, line in self.lines.items():
                if name in index:
                    line.set_data(t, y[:, index[name]])
            for key, ax in self.axes.items():
                if key != "text" and self._scale(ax, t):
                    self._limits_changed = True
            self.data = {"time": t, **{lab: y[:, i] for lab, i in index.items()}}
            self.status = status
            self.updates += 1
            self._write_text()
            self._render()
        if self._margins_on:
            self._start_margins()

    @staticmethod
    def _wanted_limits(ax, t) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """The limits this axes' data needs (``None`` if it has no finite data)."""
        # From the data directly: relim/autoscale walk every artist (slower).
        vals = [np.asarray(line.get_ydata(), float) for line in ax.get_lines()]
        vals = np.concatenate([v[np.isfinite(v)] for v in vals]) if vals else np.zeros(0)
        if not vals.size or not len(t):
            return None
        return (float(t[0]), float(t[-1])), (float(vals.min()), float(vals.max()))

    @staticmethod
    def _scale(ax, t) -> bool:
        """Rescale ``ax`` only when its data leaves the limits or fills too little of them.

        A y-range is kept while the data lies inside it and spans at least a third of it;
        otherwise it becomes the data's range with 10 % headroom on each side.  Keeping
        the limits keeps the ticks, so the picture can be redrawn by drawing the lines
        alone over a saved background.  Returns whether the limits changed.
        """
        wanted = DesignExplorer._wanted_limits(ax, t)
        if wanted is None:
            return False
        (t0, t1), (lo, hi) = wanted
        changed = False
        if ax.get_xlim() != (t0, t1):
            ax.set_xlim(t0, t1)
            changed = True
        ylo, yhi = ax.get_ylim()
        span = hi - lo
        inside = ylo <= lo and hi <= yhi
        if not (inside and span >= (yhi - ylo) / 3.0):
            pad = 0.1 * span or 0.05 * max(abs(hi), 1.0)
            ax.set_ylim(lo - pad, hi + pad)
            changed = True
        return changed

    def _render(self, *, full: bool = False) -> None:
        """Redraw the widget's picture (only once a widget shows it).

        Parameters
        ----------
        full : bool, optional
            Draw everything again even if no axes changed its limits.

        The axes, ticks, titles and legends are drawn once into a background; while no
        axes changes its limits, an update restores that background and draws only the
        lines and the text box over it (blitting), which costs a few per cent of a full
        draw.  The result equals a full draw except where a line crosses a spine or a
        legend (drawn under instead of over it).
        """
        image = getattr(self, "_image", None)
        if image is not None:
            image.value = self.picture(full=full)

    def picture(self, *, full: bool = False) -> bytes:
        """The figure as PNG bytes, blitted over the saved background where possible.

        Parameters
        ----------
        full : bool, optional
            Draw everything again even if no axes changed its limits.
        """
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        fig = self.figure
        canvas = fig.canvas
        if not isinstance(canvas, FigureCanvasAgg):
            canvas = FigureCanvasAgg(fig)
        dynamic = [*self.lines.values(), *([self._text] if self._text is not None else [])]
        if full or self._background is None or self._limits_changed:
            # Animated artists are left out of a draw; only for the background, so an
            # ordinary draw of the figure (a notebook showing it) still has everything.
            for artist in dynamic:
                artist.set_animated(True)
            try:
                canvas.draw()
            finally:
                for artist in dynamic:
                    artist.set_animated(False)
            self._background = canvas.copy_from_bbox(fig.bbox)
            self._limits_changed = False
            self.full_redraws += 1
        else:
            canvas.restore_region(self._background)
        for artist in dynamic:
            artist.axes.draw_artist(artist)
        return png_bytes(np.asarray(canvas.buffer_rgba())[..., :3])

    def _write_text(self) -> None:
        vals = "\n".join(
            f"{self._specs[k].label or k:>12} = {v:.4g}" for k, v in self.values.items()
        )
        if self._text is not None:
            self._text.set_text(f"{vals}\n\n{self.status}\n{self.margin_text}")
        if self._html is not None:
            import html

            # The sliders show the values; text is cheaper as text than as pixels.
            text = f"{self.status}\n{self.margin_text}"
            self._html.value = f"<pre>{html.escape(text)}</pre>"

    def set(self, key: str, value: float) -> None:
        """Move one slider (the same as releasing it at ``value``).

        Parameters
        ----------
        key : str
            A slider's key.
        value : float
            Its new value (clipped to the slider's range).
        """
        if key not in self._specs:
            import difflib

            close = difflib.get_close_matches(key, list(self._specs), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ValueError(f"no slider {key!r}{hint} (sliders: {list(self._specs)})")
        s = self._specs[key]
        self.values[key] = float(np.clip(value, s.low, s.high))
        if self._sliders is not None and self._sliders[key].value != self.values[key]:
            self._sliders[key].value = self.values[key]  # its observer calls _changed
            return
        self._changed()

    def _changed(self) -> None:
        wait = self._last + self.throttle - time.monotonic()
        if wait <= 0:
            self.update()
            return
        if self._timer is None or not self._timer.is_alive():
            self._timer = threading.Timer(wait, self.update)
            self._timer.daemon = True
            self._timer.start()

    def flush(self) -> None:
        """Run a coalesced update now (if one is waiting)."""
        if self._timer is not None and self._timer.is_alive():
            self._timer.cancel()
            self.update()

    # -------------------------------------------------------------------- margins
    def _start_margins(self) -> None:
        gains = {k: v for k, v in self.values.items()
                 if k.startswith(("controller.", "observer.", "performance."))}  # fmt: skip
        key = tuple(sorted(gains.items()))
        if getattr(self, "_margin_key", None) == key:
            return
        self._margin_key = key
        self.margin_text = "margins: computing…"
        self._write_text()
        thread = threading.Thread(target=self._margins, args=(key,), daemon=True)
        thread.start()
        self._margin_thread = thread

    def _margins(self, key) -> None:
        from .tuning.margin import design_margin

        full = {k: v for k, v in self.params().items()
                if k.startswith(("controller.", "observer.", "performance."))}  # fmt: skip
        try:
            res = design_margin("paper_loop", self._margin_kwargs, full, n_freq=150)
            text = (
                f"multiloop disk margin α = {res['disk_margin']:.3f}\n"
                f"  ±{res['disk_gain_margin_db']:.2f} dB, ±{res['disk_phase_margin_deg']:.1f}°"
                f" at {res['disk_frequency_rad_s']:.3g} rad/s"
            )
        except Exception as err:  # shown, never raised into the widget's event loop
            text = f"margins: {type(err).__name__}: {err}"
        if self._margin_key == key:
            self.margin_text = text
            with self._lock:
                self._write_text()
                self._render()

    def wait_margins(self, timeout: float = 120.0) -> str:
        """Wait for the background margin computation; returns its text.

        Parameters
        ----------
        timeout : float, optional
            Seconds to wait at most.
        """
        thread = getattr(self, "_margin_thread", None)
        if thread is not None:
            thread.join(timeout)
        return self.margin_text

    # -------------------------------------------------------------------- widgets
    def widget(self):
        """The ipywidgets box: sliders beside the figure (in a notebook)."""
        import ipywidgets as widgets

        if self._sliders is None:
            self._sliders = {}
            for key, s in self._specs.items():
                w = widgets.FloatSlider(
                    value=self.values[key], min=s.low, max=s.high, step=s.step,
                    description=s.label or key, continuous_update=False,
                    style={"description_width": "initial"},
                )  # fmt: skip
                w.observe(self._on_slider(key), names="value")
                self._sliders[key] = w
        if getattr(self, "_image", None) is None:
            # A PNG the kernel redraws on every update: works in any front end, no
            # interactive matplotlib back end needed.  The status and margins go to an
            # HTML box below it (the sliders show the values), so the picture holds only
            # what moves with the data and can be blitted.
            self._image = widgets.Image(format="png")
            self._html = widgets.HTML()
            self._build_figure(text_panel=False)
            self.update()
        return widgets.HBox([widgets.VBox(list(self._sliders.values())),
                             widgets.VBox([self._image, self._html])])  # fmt: skip

    def _on_slider(self, key):
        def handler(change):
            self.values[key] = float(change["new"])
            self._changed()

        return handler

    @property
    def sliders(self) -> dict:
        """The ipywidgets sliders by key (built on first use)."""
        if self._sliders is None:
            self.widget()
        return self._sliders
