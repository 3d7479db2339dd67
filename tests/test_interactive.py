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
    image = box.children[1]
    assert image.value[:8] == b"\x89PNG\r\n\x1a\n"  # the picture was redrawn


@pytest.mark.slow
def test_margins_of_the_current_gains_arrive_in_the_background():
    ex = DesignExplorer(paper_loop(), t_final=1.0, throttle=0.0, margins=True)
    text = ex.wait_margins(600)
    assert "multiloop disk margin" in text, text
