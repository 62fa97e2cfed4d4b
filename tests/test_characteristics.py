"""Characteristics, bilinear fits and the equivalent trilinear law."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import minimize

from railtrack.characteristics import (Bilinear, HertzBallast, MixedPad, PadCurve,
                                       fit_bilinear, sample_curve)
from railtrack.equivalent import applicability_limit, series_stiffness
from railtrack.errors import ParameterError


@settings(max_examples=40, deadline=None)
@given(ke=st.floats(5e6, 1e8), ratio=st.floats(1.5, 20), u0=st.floats(0.1e-3, 0.8e-3))
def test_fit_recovers_an_exact_bilinear_law(ke, ratio, u0):
    law = Bilinear(ke, ke * ratio, u0)
    u = np.linspace(0, 2.5 * u0, 301)
    fit = fit_bilinear(u, law.load(u))
    assert fit.law.k_elastic == pytest.approx(ke, rel=1e-6)
    assert fit.law.k_rigid == pytest.approx(ke * ratio, rel=1e-6)
    assert fit.law.u_transition == pytest.approx(u0, rel=1e-5)
    assert fit.rms_error < 1e-8


@settings(max_examples=15, deadline=None)
@given(K=st.floats(1e8, 5e8), delta=st.floats(0.05e-3, 0.5e-3), Qc=st.floats(3e3, 2e4))
def test_fit_is_a_least_squares_minimum(K, delta, Qc):
    """No perturbation of (k_e, k_r, u_0) found by an independent optimiser does better."""
    u, Q = sample_curve(PadCurve(K, delta, Qc), 50e3)
    fit = fit_bilinear(u, Q)

    def sse(x):
        return np.sum((Bilinear(*x).load(u) - Q) ** 2)

    x0 = [fit.law.k_elastic, fit.law.k_rigid, fit.law.u_transition]
    best = minimize(lambda s: sse(np.array(x0) * s), np.ones(3), method="Nelder-Mead",
                    options={"xatol": 1e-10, "fatol": 1e-12})
    assert sse(x0) <= best.fun * (1 + 1e-7)


def test_curves_invert_and_mix():
    soft, stiff = PadCurve(2.8e8, 0.4e-3, 7e3), PadCurve(2.9e8, 0.17e-3, 1e4)
    Q = np.linspace(0, 60e3, 50)
    for c in (soft, stiff, MixedPad(soft, stiff, 0.3), HertzBallast(1.35e9)):
        assert np.allclose(c.load(c.deflection(Q)), Q, rtol=1e-10, atol=1e-6)
    mid = MixedPad(soft, stiff, 0.5)
    assert np.allclose(mid.deflection(Q), (soft.deflection(Q) + stiff.deflection(Q)) / 2)
    # hardening: stiffness increases with load
    assert np.all(np.diff(1 / soft.compliance(Q)) > 0)


@pytest.mark.parametrize("u,Q,what", [
    ([0, 1e-4, 2e-4, 1.5e-4, 3e-4], [0, 1, 2, 3, 4], "strictly increasing"),
    ([0, 1e-4, 2e-4, 3e-4], [0, 3, 2, 4], "non-decreasing"),
    ([0, 1e-4, 2e-4, 3e-4], [-1, 1, 2, 4], ">= 0"),
    ([0, 1e-4, np.nan, 3e-4], [0, 1, 2, 4], "finite"),
    ([0, 1e-4], [0, 1], "length >= 4"),
])
def test_bad_load_deflection_data(u, Q, what):
    with pytest.raises(ParameterError, match=what):
        fit_bilinear(u, Q)


def test_bad_curve_parameters():
    with pytest.raises(ParameterError, match="K_r"):
        PadCurve(-1.0, 1e-4, 1e4)
    with pytest.raises(ParameterError, match="C_H"):
        HertzBallast(0.0)
    with pytest.raises(ParameterError, match=r"\[0, 1\]"):
        MixedPad(PadCurve(1e8, 1e-4, 1e4), PadCurve(1e8, 1e-4, 1e4), 1.5)


def _law(params, pad):
    return params.variant(pad).law


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_trilinear_law_is_the_series_combination(params, pad):
    law = _law(params, pad)
    k1, k2, k3 = law.slopes
    assert k1 < k2 < k3
    assert k3 == pytest.approx(series_stiffness(law.k1r, law.k2r))
    assert law.w12 < law.w23
    # the law is the inverse of the series deflection of the two bilinear laws
    q = np.linspace(1.0, 3 * law.q23, 500)
    assert np.allclose(law.load(law.deflection(q)), q, rtol=1e-12)
    # slopes by finite differences inside each portion
    for (wa, wb), k in (((0.2 * law.w12, 0.8 * law.w12), k1),
                        ((law.w12 * 1.0001 + 0.0, law.w23 * 0.9999), k2),
                        ((1.1 * law.w23, 2 * law.w23), k3)):
        assert (law.load(wb) - law.load(wa)) / (wb - wa) == pytest.approx(k, rel=1e-9)


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_applicability_limit_is_where_the_error_reaches_5_percent(params, pad):
    v = params.variant(pad)
    law, curve, ballast = v.law, v.pad_curve, params.ballast
    P = np.geomspace(law.q23 * law.d, 200e3, 20000)
    w = curve.deflection(P) + ballast.deflection(P)
    err = np.abs(law.load(w) * law.d - P) / P
    at = np.interp(v.w_limit, w, err)
    assert at == pytest.approx(0.05, abs=2e-4)
    best = np.argmin(err)
    inside = (w >= w[best]) & (w < v.w_limit * 0.999)
    assert np.all(err[inside] <= 0.05)
    assert applicability_limit(law, curve, ballast, 0.10) > v.w_limit
