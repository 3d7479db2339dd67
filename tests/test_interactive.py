"""Tests of ftcblocks.interactive: the design explorer driven without a browser."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from ftcblocks import simulate
from ftcblocks.interactive import DesignExplorer, Slider
from ftcblocks.paper import paper_loop


@pytest.fixture(scope="module")
def explorer():
    return DesignExplorer(paper_loop(), t_final=3.0, throttle=0.0, margins=False)


def test_a_slider_change_resimulates_with_its_value(explorer):
    explorer.set("controller.lambda2", 20.0)
    explorer.set("fault.effectiveness[0]", 0.3)
    # The same run through the python-control-shaped front end (compiled engine), by hand.
    params = {"controller.lambda2": np.full(3, 20.0),
              "fault.effectiveness": np.array([0.3, 1.0, 1.0, 0.7])}  # fmt: skip
    resp = simulate(paper_loop(), 3.0, params=params)
    labels = list(resp.output_labels)
    t_ref = np.asarray(resp.time)
    for name in ("e[0]", "e[2]", "dhat[1]", "u[3]", "bound_hi[0]"):
        line = explorer.lines[name]
        t, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
        k = np.searchsorted(t_ref, t - 1e-12)
        # Same engine, same kernels, same parameters: equal to round-off.
        assert_allclose(y, np.asarray(resp.outputs)[labels.index(name), k], rtol=0, atol=1e-12)
    assert explorer.status.startswith("held")
    assert "Λ₂ =" in explorer._text.get_text() and "20" in explorer._text.get_text()


def test_a_bound_loss_is_shown_not_raised(explorer):
    explorer.set("fault.effectiveness[0]", 0.0)
    explorer.set("fault.effectiveness[3]", 0.0)
    explorer.set("controller.lambda2", 1.0)
    assert explorer.status.startswith("stopped:") and "bound" in explorer.status
    y = np.asarray(explorer.lines["e[0]"].get_ydata())
    assert np.isnan(y[-1])  # nothing drawn past the stop
    explorer.set("fault.effectiveness[0]", 0.5)
    explorer.set("fault.effectiveness[3]", 0.7)
    explorer.set("controller.lambda2", 10.0)


def test_values_are_clipped_to_the_slider_range(explorer):
    explorer.set("observer.l1", 5.0)
    assert explorer.values["observer.l1"] == 0.98
    explorer.set("observer.l1", 0.88)


def test_unknown_slider_and_unknown_key_are_refused(explorer):
    with pytest.raises(ValueError, match="did you mean controller.lambda2"):
        explorer.set("controller.lamda2", 3.0)
    with pytest.raises(ValueError, match="controller.lamda1"):
        DesignExplorer(paper_loop(), sliders=[Slider("controller.lamda1", 0, 1, 0.1)],
                       margins=False)  # fmt: skip


def test_releases_closer_than_the_throttle_are_coalesced():
    ex = DesignExplorer(paper_loop(), t_final=1.0, throttle=60.0, margins=False)
    n = ex.updates
    ex.set("controller.lambda2", 12.0)
    ex.set("controller.lambda2", 14.0)
    assert ex.updates == n  # both waiting
    ex.flush()
    assert ex.updates == n + 1
    assert ex.values["controller.lambda2"] == 14.0


def test_the_widget_sliders_drive_the_same_logic():
    pytest.importorskip("ipywidgets")
    ex = DesignExplorer(paper_loop(), t_final=1.0, throttle=0.0, margins=False)
    box = ex.widget()
    n = ex.updates
    ex.sliders["controller.nu"].value = 1.0
    assert ex.updates == n + 1 and ex.values["controller.nu"] == 1.0
    image, text = box.children[1].children
    assert image.value[:8] == b"\x89PNG\r\n\x1a\n"  # the picture was redrawn
    assert "held the bound" in text.value and "margins" in text.value
    # The widget's figure has no text panel (the HTML box carries it): thrust spans the row.
    assert "text" not in ex.axes and ex._text is None


@pytest.mark.slow
def test_margins_of_the_current_gains_arrive_in_the_background():
    ex = DesignExplorer(paper_loop(), t_final=1.0, throttle=0.0, margins=True)
    text = ex.wait_margins(600)
    assert "multiloop disk margin" in text, text


def _pixels(png: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)


def _plain_draw(ex) -> np.ndarray:
    """The figure drawn by matplotlib the ordinary way (no saved background, no blitting)."""
    import io

    buf = io.BytesIO()
    ex.figure.savefig(buf, format="png", dpi=ex.figure.dpi)
    return _pixels(buf.getvalue())


def test_the_blitted_picture_equals_an_ordinary_draw(explorer):
    explorer.set("controller.lambda2", 10.0)
    before = _pixels(explorer.picture(full=True))
    n = explorer.full_redraws
    explorer.set("controller.lambda2", 10.5)  # a small move: every axes keeps its limits
    blitted = _pixels(explorer.picture())
    assert explorer.full_redraws == n, "a small move should not redraw the background"
    truth = _plain_draw(explorer)
    assert blitted.shape == truth.shape
    differ = np.any(blitted != truth, axis=-1).mean()
    changed = np.any(before != truth, axis=-1).mean()
    # Equal but where a line crosses a spine or a legend (drawn under it in an ordinary
    # draw, over it when blitted): well under 1 % of the pixels; the old picture differs more.
    assert differ < 0.01, differ
    assert changed > 2 * differ, (changed, differ)


def test_a_move_that_leaves_the_limits_redraws_everything(explorer):
    explorer.picture(full=True)
    n = explorer.full_redraws
    explorer.set("fault.bias[0]", 4.0)  # the disturbance estimate leaves its old range
    explorer.picture()
    assert explorer.full_redraws == n + 1
    explorer.set("fault.bias[0]", 0.0)


@pytest.mark.parametrize("shape", [(1, 1), (7, 13), (600, 880)])
def test_png_bytes_decode_to_the_same_pixels(shape):
    from ftcblocks.interactive import png_bytes

    rgb = np.random.default_rng(0).integers(0, 256, (*shape, 3), dtype=np.uint8)
    assert_allclose(_pixels(png_bytes(rgb)), rgb, rtol=0, atol=0)  # lossless: exact


def test_png_bytes_refuses_what_is_not_rgb():
    from ftcblocks.interactive import png_bytes

    with pytest.raises(ValueError, match=r"shape \(height, width, 3\)"):
        png_bytes(np.zeros((4, 4, 4), np.uint8))
