"""Linear vs nonlinear: the delay margin predicted on one thruster against simulation."""

import pytest

from ftcblocks.studies.delay_check import delay_check, linear_delay_margins, swing_growth

H = 1e-3


def _check(channel, **kwargs):
    check = delay_check(channel, h=H, low=0, high=64, **kwargs)
    for model, margin in check.margins.items():
        assert 0.005 < margin < 0.1  # a real, finite margin of tens of samples
        # continuous: within one sample plus the ZOH's half sample; sampled: one sample
        assert check.agrees(model), (model, margin, check.simulated)
    return check


@pytest.mark.slow
def test_destabilizing_delay_matches_both_linear_margins_on_thruster_0():
    check = _check(0, models=("continuous", "sampled"), n_freq=600)
    assert check.tolerance("sampled") == H and check.tolerance("continuous") == 1.5 * H
    # the bisection's answer is a boundary: stable one sample below it, unstable at it
    assert swing_growth(check.steps - 1, 0, h=H) < 1 < swing_growth(check.steps, 0, h=H)


@pytest.mark.slow
@pytest.mark.parametrize("channel", [1, 2, 3])
def test_destabilizing_delay_matches_both_linear_margins(channel):
    _check(channel, models=("continuous", "sampled"))


def test_a_large_transient_is_not_the_linear_question():
    """Why the check starts at the equilibrium: with the tanh saturated, a big swing decays
    even one sample beyond the sampled-data margin, where the equilibrium is unstable."""
    margin = linear_delay_margins(0, models=("continuous",))["continuous"]
    N = int(margin / H) + 1
    assert swing_growth(N, 0, h=H) > 1  # small perturbation: grows
    assert swing_growth(N, 0, h=H, amplitude=0.3) < 1  # large one: decays


@pytest.mark.parametrize(
    "kwargs, match", [(dict(models=("bode",)), "models"), (dict(models=()), "models")]
)
def test_bad_models_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        linear_delay_margins(0, **kwargs)
