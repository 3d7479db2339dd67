r"""Exact spectral and frequency analysis of the learning observers (ILO and TLO).

Per axis the learning observer of the paper (its Eq. (4); :doc:`/model`) is

.. math::

    \dot{\hat\chi}_2 = f + Ju + q\tilde\chi_2 + \hat d, \qquad
    \hat d(t) = l_1 \hat d(t-T) + l_2 \tilde\chi_2(t) + l_3 \tilde\chi_2(t-T),
    \qquad \tilde\chi_2 = \chi_2 - \hat\chi_2 ,

so that, with :math:`\dot\chi_2 = f + Ju + d_l`, the estimation error obeys
:math:`\dot{\tilde\chi}_2 = d_l - \hat d - q\tilde\chi_2`.  The *improved* observer (ILO)
has :math:`l_3 \ne 0`; the *traditional* one (TLO) is the same with :math:`l_3 = 0`.

Derivation of the characteristic function
-----------------------------------------
Take Laplace transforms with zero history (:math:`E = \mathcal{L}\tilde\chi_2`,
:math:`z = e^{-sT}`).  The learning law gives :math:`\hat D (1 - l_1 z) = (l_2 + l_3 z) E`,
i.e. :math:`\hat D = K(s) E` with

.. math::  K(s) = \frac{l_2 + l_3 e^{-sT}}{1 - l_1 e^{-sT}} .

The error equation gives :math:`(s + q) E = D_l - \hat D = D_l - K E`, hence
:math:`E = D_l / (s + q + K)`.  Multiplying the denominator by :math:`1 - l_1 z`:

.. math::

    \Delta(s) = (s + q)(1 - l_1 e^{-sT}) + l_2 + l_3 e^{-sT}, \qquad
    \Delta'(s) = 1 - l_1 e^{-sT} + T e^{-sT}\,\bigl(l_1 (s + q) - l_3\bigr).

The estimation transfers are :math:`\hat D / D_l = K/(s + q + K)` and
:math:`\tilde D / D_l = (s + q)(1 - l_1 e^{-sT}) / \Delta(s)`, with
:math:`\tilde d = d_l - \hat d`; at :math:`s = 0` the DC gain of :math:`d_l \to \hat d` is
:math:`1 / (1 + q(1 - l_1)/(l_2 + l_3))`.

Because :math:`s` multiplies :math:`1 - l_1 e^{-sT}`, the equation is *neutral*: besides
finitely many other roots, it has one infinite chain of roots approaching the zeros of
:math:`1 - l_1 e^{-sT}`, namely :math:`s_k = (\ln|l_1| + j(\arg l_1 + 2\pi k))/T`.  Near
:math:`s_k`, :math:`1 - l_1 e^{-sT} \approx -(l_2 + l_3/l_1)/(s + q)`, so the chain members
differ from :math:`s_k` by :math:`O(1/k)` and their real parts tend to
:math:`\ln|l_1|/T`.  The spectral abscissa (the supremum of the real parts of all roots)
is therefore the larger of the rightmost root found and :math:`\ln|l_1|/T`;
:func:`.spectral_abscissa` reports both parts.  :math:`|l_1| < 1` is necessary for
stability.

Method for the roots (:func:`.find_roots`)
------------------------------------------
*Root-free regions.*  Let :math:`c = \ln|l_1|/T`.  For :math:`\operatorname{Re}s \ge
\sigma > c` put :math:`\rho = |l_1| e^{-\sigma T} < 1`; then
:math:`|\Delta(s)| \ge |s+q|(1-\rho) - l_2 - |l_3| e^{-\sigma T}`, so every root with
:math:`\operatorname{Re}s \ge \sigma` lies in the disc
:math:`|s + q| \le R_+(\sigma) = (|l_2| + |l_3| e^{-\sigma T}) / (1 - \rho)`.  For
:math:`\operatorname{Re}s \le \sigma < c`, with :math:`\rho' = |l_1| e^{-\sigma T} > 1`,
dividing by :math:`|e^{-sT}|` gives :math:`|s + q| \le R_-(\sigma) = (|l_2| e^{\sigma T} +
|l_3|) / (|l_1| (1 - 1/\rho'))`.  All roots outside the strip :math:`c - 1/T < \operatorname{Re}s
< c + 1/T` are therefore in two bounded sets (:func:`.root_bound`).

*(a) Multi-start Newton.*  Newton's iteration :math:`s \leftarrow s - \Delta/\Delta'`
(vectorized numpy, damped step) is started from a grid covering the bounded sets and the
strip up to :math:`|\operatorname{Im}s| \le` ``im_max``, plus the chain asymptotes
:math:`s_k`; converged points with a small residual are clustered into distinct roots
(upper half plane, mirrored; the coefficients are real).

*(b) Argument principle.*  :func:`.count_roots` counts the zeros inside a rectangle as the
winding number of :math:`\Delta` along its boundary, with the boundary sampled adaptively
until every phase increment is below ``max_phase_step``.  :func:`.spectral_abscissa` uses
it on the rectangle :math:`[\alpha + m, -q + R_+(\alpha+m)] \times [-R_+, R_+]`, which by the
bound above contains *every* root with :math:`\operatorname{Re}s \ge \alpha + m`: a count
of zero proves that no root was missed to the right of the reported abscissa
:math:`\alpha` (up to the margin :math:`m`).

Sampled-data observer (:func:`.sampled_spectrum`)
-------------------------------------------------
With step :math:`h = T/N`, forward Euler
:math:`\hat\chi_2(k+1) = \hat\chi_2(k) + h(f + Ju + q\tilde\chi_2(k) + \hat d(k))`,
:math:`\hat d(k) = l_1\hat d(k-N) + l_2\tilde\chi_2(k) + l_3\tilde\chi_2(k-N)` and an exact
plant give :math:`e(k+1) = (1 - hq)e(k) - h\hat d(k) + (\text{forcing})`.  The z-transform
gives :math:`(z - 1 + hq)(1 - l_1 z^{-N}) + h(l_2 + l_3 z^{-N}) = 0`, i.e. the degree
:math:`N + 1` polynomial

.. math::

    z^{N+1} + (hq + hl_2 - 1) z^N - l_1 z + l_1(1 - hq) + h l_3 = 0 .

Its roots near :math:`z^N = l_1` are the sampled images of the chain
(:math:`z = e^{s_k h}`), one of them at :math:`z \approx -|l_1|^{1/N}` (the Nyquist
frequency :math:`\pi/h`), which has no continuous-time counterpart.

Sufficient conditions (29)-(31) of the paper (:func:`.sufficient_conditions`)
-----------------------------------------------------------------------------
Reconstructed from the text copy (lines 125-160; minus signs, fractions and squares lost
there).  The error :math:`\tilde d = l_1\tilde d(\vartheta) - l_2\tilde\chi_2 -
l_3\tilde\chi_2(\vartheta) + k(t)` is squared and its six cross terms bounded by Young's
inequality with constants :math:`c_1, \dots, c_6 > 0`, giving Eq. (23) with

.. math::

    m_1 = 1 + c_1 + c_2 + c_3,\quad m_2 = 1 + 1/c_1 + c_4 + c_5,\quad
    m_3 = 1 + 1/c_2 + 1/c_4 + c_6,\quad m_4 = 1 + 1/c_3 + 1/c_5 + 1/c_6 .

With :math:`V_L = \tfrac12|\tilde\chi_2|^2 + \int_{t-T}^t |\tilde d|^2 + |\tilde\chi_2|^2`,
:math:`\tilde d^T\tilde\chi_2 \le \tfrac{c_7}{2}|\tilde\chi_2|^2 + \tfrac{1}{2c_7}|\tilde d|^2`
and any :math:`\zeta > 0`, and :math:`a = 1 + \zeta + 1/(2c_7)`, the conditions read

.. math::

    k_1 = \lambda_{\min}(Q) - \tfrac{c_7}{2} - a\,m_2 l_2^2 > 0, \qquad
    k_2 = 1 - a\,m_1 l_1^2 \ge 0, \qquad
    k_3 = 1 - a\,m_3 l_3^2 \ge 0 .

(">" survived in (29); the relation lost in (30)-(31) is read as "≥".)  The derivation of
(27) actually yields :math:`\lambda_{\min}(Q) - c_7/2 - 1` before the substitution; the
``-1`` is missing from the printed (28)-(29).  ``variant="printed"`` uses (29) as printed,
``variant="derived"`` includes the ``-1``.  Since :math:`a > 1` and :math:`m_i > 1`,
necessary conditions are :math:`l_2^2 < \lambda_{\min}(Q)`, :math:`l_1^2 < 1`,
:math:`l_3^2 < 1`; at the paper's gains :math:`k_1 < 16 - 81 < 0` and :math:`k_3 < 1 - 169`.

Layout
------
One module per job: :mod:`~ftcblocks.observer_analysis.gains` (the paper's gains as dicts,
from :class:`~ftcblocks.blocks.observers.LearningObserverGains`; ``delay`` is T below),
:mod:`~ftcblocks.observer_analysis.spectrum` (characteristic function, roots, spectral
abscissa), :mod:`~ftcblocks.observer_analysis.sampled` (sampled observer),
:mod:`~ftcblocks.observer_analysis.transfer` (estimation transfers),
:mod:`~ftcblocks.observer_analysis.conditions` (the paper's sufficient conditions),
:mod:`~ftcblocks.observer_analysis.charts` (stability charts),
:mod:`~ftcblocks.observer_analysis.timedomain` (error simulation, decay fit),
:mod:`~ftcblocks.observer_analysis.pade` (Padé model) and
:mod:`~ftcblocks.observer_analysis.plots` (plotting).  Every public name is re-exported here.
"""

from __future__ import annotations

from .charts import stability_chart
from .conditions import (
    ConditionsResult,
    check_sufficient_conditions,
    conditions_margin_reduced,
    sufficient_conditions,
)
from .gains import GAIN_NAMES, PAPER_ILO, PAPER_TLO, gain_dict
from .pade import pade_convergence, pade_error_system
from .plots import plot_estimation_error, plot_roots, plot_stability_chart
from .sampled import SampledSpectrum, sampled_characteristic_polynomial, sampled_spectrum
from .spectrum import (
    SpectralAbscissa,
    chain_abscissa,
    characteristic_derivative,
    characteristic_function,
    count_roots,
    find_roots,
    root_bound,
    spectral_abscissa,
)
from .timedomain import ErrorSimulation, fit_decay_rate, simulate_error_dynamics
from .transfer import (
    estimation_bias,
    estimation_dc_gain,
    estimation_error_frd,
    estimation_error_table,
    estimation_frd,
)

__all__ = [
    "PAPER_ILO",
    "PAPER_TLO",
    "GAIN_NAMES",
    "gain_dict",
    "SpectralAbscissa",
    "SampledSpectrum",
    "ConditionsResult",
    "ErrorSimulation",
    "characteristic_function",
    "characteristic_derivative",
    "chain_abscissa",
    "root_bound",
    "find_roots",
    "count_roots",
    "spectral_abscissa",
    "sampled_characteristic_polynomial",
    "sampled_spectrum",
    "estimation_dc_gain",
    "estimation_bias",
    "estimation_frd",
    "estimation_error_frd",
    "estimation_error_table",
    "sufficient_conditions",
    "check_sufficient_conditions",
    "conditions_margin_reduced",
    "stability_chart",
    "simulate_error_dynamics",
    "fit_decay_rate",
    "pade_error_system",
    "pade_convergence",
    "plot_stability_chart",
    "plot_roots",
    "plot_estimation_error",
]
