"""Linear vs nonlinear: the delay margin predicted on one thruster against simulation."""

import math

import pytest

from ftcblocks.studies.delay_check import delay_check, linear_delay_margin, swing_growth

H = 1e-3


def test_simulated_stability_boundary_lies_within_the_tolerance_of_the_margin():
    """Quick form: stable 1.5 samples below the predicted margin, unstable 1.5 above."""
    margin = linear_delay_margin(0)
    assert 0.005 < margin < 0.1  # a real, finite margin of tens of samples
    below = math.floor(margin / H - 1.5)
    above = math.ceil(margin / H + 1.5)
    assert swing_growth(below, 0, h=H) < 1
    assert swing_growth(above, 0, h=H) > 1


@pytest.mark.slow
def test_bisection_finds_the_linear_delay_margin():
    check = delay_check(0, h=H, low=0, high=64, t_final=6.0)
    # continuous model: within one sample plus the ZOH's half sample
    assert check.agrees, check
    assert abs(check.simulated - check.linear_margin) <= 1.5 * H
