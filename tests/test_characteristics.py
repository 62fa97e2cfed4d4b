"""Characteristics, bilinear fits and the equivalent trilinear law (docs/model.md sections 1, 2).

References: the compliance form and the Hertz law written out from the parameter file's
numbers, an independent least-squares bilinear fit and trilinear law
(``reference.bilinear_fit``, ``reference.trilinear``), an independent optimiser.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.optimize import brentq, minimize

from railtrack.track.characteristics import (HertzBallast, MixedPad, PadCurve,
                                       fit_bilinear, sample_curve)
from railtrack.track.equivalent import applicability_limit
from railtrack.errors import ParameterError
import reference as R
from reference import max_rel

P = R.read_toml()
T = R.Track(P)
PADS = ("soft", "medium", "stiff")


@settings(max_examples=40, deadline=None)
@given(ke=st.floats(5e6, 1e8), ratio=st.floats(1.5, 20), u0=st.floats(0.1e-3, 0.8e-3))
def test_fit_recovers_an_exact_bilinear_law(ke, ratio, u0):
    u = np.linspace(0, 2.5 * u0, 301)
    Q = np.where(u <= u0, ke * u, ke * u0 + ke * ratio * (u - u0))  # written out
    fit = fit_bilinear(u, Q)
    got = np.array([fit.law.k_elastic, fit.law.k_rigid, fit.law.u_transition])
    err = max_rel(got, [ke, ke * ratio, u0])  # measured ≤ 2.1e-14 over 300 examples
    assert err <= 1e-13, f"(k_e, k_r, u0) off by {err:.2e}"
    assert fit.rms_error <= 3e-15, fit.rms_error  # measured ≤ 5e-16


@settings(max_examples=15, deadline=None)
@given(K=st.floats(1e8, 5e8), delta=st.floats(0.05e-3, 0.5e-3), Qc=st.floats(3e3, 2e4))
def test_fit_is_a_least_squares_minimum(K, delta, Qc):
    """No perturbation of (k_e, k_r, u_0) found by an independent optimiser does better."""
    u, Q = sample_curve(PadCurve(K, delta, Qc), 50e3)
    fit = fit_bilinear(u, Q)

    def sse(x):
        k_e, k_r, u0 = x
        return np.sum((np.where(u <= u0, k_e * u, k_e * u0 + k_r * (u - u0)) - Q) ** 2)

    x0 = [fit.law.k_elastic, fit.law.k_rigid, fit.law.u_transition]
    best = minimize(lambda s: sse(np.array(x0) * s), np.ones(3), method="Nelder-Mead",
                    options={"xatol": 1e-10, "fatol": 1e-12})
    assert sse(x0) <= best.fun * (1 + 1e-7), (sse(x0), best.fun)


@pytest.mark.parametrize("pad", PADS)
def test_pad_fits_against_an_independent_fit(params, pad):
    """Bilinear fits of pad and ballast and their rms errors: library against a fit written in
    the test from the file's curve parameters (201 samples uniform in deflection)."""
    law = R.trilinear(P, pad)
    v = params.variant(pad)
    for fit, ref, rms in ((v.pad_fit, law["fit_pad"], law["rms_pad"]),
                          (v.ballast_fit, law["fit_ballast"], law["rms_ballast"])):
        got = [fit.law.k_elastic, fit.law.k_rigid, fit.law.u_transition]
        err = max_rel(got, ref)  # measured ≤ 3.7e-9 (golden section vs bounded search)
        assert err <= 2e-8, f"{fit.name}: (k_e, k_r, u0) off by {err:.2e}"
        e_rms = abs(fit.rms_error / rms - 1)  # measured 9e-16 (flat minimum)
        assert e_rms <= 1e-12, f"{fit.name}: rms error {fit.rms_error} vs {rms}"


@pytest.mark.parametrize("pad", PADS)
def test_curves_are_the_parameter_file_laws(params, pad):
    """Deflection, compliance and load of the pad curves and the ballast against the compliance
    form and the Hertz law written out, a central difference and root finding."""
    Q = np.linspace(500, 60e3, 50)
    c = params.pad_curve(pad)
    e_u = max_rel(c.deflection(Q), R.pad_deflection(P, pad, Q))  # measured 0 (same sums)
    assert e_u <= 1e-14, f"deflection off by {e_u:.2e}"
    h = 1e-3
    fd = (R.pad_deflection(P, pad, Q + h) - R.pad_deflection(P, pad, Q - h)) / (2 * h)
    e_c = max_rel(c.compliance(Q), fd)  # measured ≤ 2.2e-8 (rounding of the difference)
    assert e_c <= 1e-7, f"compliance off by {e_c:.2e}"
    u = R.pad_deflection(P, pad, Q)
    ref = [brentq(lambda q: R.pad_deflection(P, pad, q) - x, 0, 1e6, xtol=1e-9) for x in u]
    e_q = max_rel(c.load(u), ref)  # measured ≤ 1.1e-15
    assert e_q <= 1e-12, f"load inversion off by {e_q:.2e}"
    b = params.ballast
    e_b = max_rel(b.deflection(Q), R.ballast_deflection(P, Q))
    e_bl = max_rel(b.load(R.ballast_deflection(P, Q)), Q)
    assert e_b <= 1e-14 and e_bl <= 1e-12, (e_b, e_bl)


def test_mixed_pads_interpolate_the_deflection():
    """MixedPad(t) = (1 − t) u_soft + t u_stiff at equal load (docs/model.md section 1)."""
    soft, stiff = PadCurve(2.8e8, 0.4e-3, 7e3), PadCurve(2.9e8, 0.17e-3, 1e4)
    Q = np.linspace(100, 60e3, 50)

    def u(K, d, Qc):
        return Q / K + d * np.tanh(Q / Qc)

    for t in (0.0, 0.3, 0.5, 1.0):
        mix = MixedPad(soft, stiff, t)
        ref = (1 - t) * u(2.8e8, 0.4e-3, 7e3) + t * u(2.9e8, 0.17e-3, 1e4)
        err = max_rel(mix.deflection(Q), ref)  # measured ≤ 2.2e-16
        assert err <= 1e-14, f"t = {t}: deflection off by {err:.2e}"
        e_inv = max_rel(mix.load(ref), Q)  # measured ≤ 1e-15
        assert e_inv <= 1e-12, f"t = {t}: load inversion off by {e_inv:.2e}"
    # a pad drifting through the band: θ(Q) = t + (t_high − t) tanh(Q/Q_s)
    for t, t_high in ((0.2, 0.9), (0.9, 0.2)):
        mix = MixedPad(soft, stiff, t, t_high=t_high, Q_s=1e4)

        def ref(Q):
            th = t + (t_high - t) * np.tanh(Q / 1e4)
            return ((1 - th) * (Q / 2.8e8 + 0.4e-3 * np.tanh(Q / 7e3))
                    + th * (Q / 2.9e8 + 0.17e-3 * np.tanh(Q / 1e4)))

        err = max_rel(mix.deflection(Q), ref(Q))  # measured ≤ 2.2e-16
        assert err <= 1e-14, f"drifting pad: deflection off by {err:.2e}"
        h = 1e-3
        e_c = max_rel(mix.compliance(Q), (ref(Q + h) - ref(Q - h)) / (2 * h))  # measured 2.3e-8
        assert e_c <= 1e-7, f"drifting pad: compliance off by {e_c:.2e}"
        e_inv = max_rel(mix.load(ref(Q)), Q)
        assert e_inv <= 1e-12, f"drifting pad: load inversion off by {e_inv:.2e}"
    hb = HertzBallast(1.35e9)
    e_h = max_rel(hb.load((Q / 1.35e9) ** (2 / 3)), Q)
    assert e_h <= 1e-14, e_h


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


@pytest.mark.parametrize("pad", PADS)
def test_trilinear_law_against_the_reference(params, pad):
    """Slopes k1, k2, k3, transitions q12, q23, w12, w23 and q(w) of the library's equivalent
    law against the reference's, built from its own fits (docs/model.md section 2)."""
    law = params.variant(pad).law
    ref = R.trilinear(P, pad)
    got = [*law.slopes, law.q12, law.q23, law.w12, law.w23, law.k1e, law.k1r, law.k2e, law.k2r]
    want = [ref[k] for k in ("k1", "k2", "k3", "q12", "q23", "w12", "w23",
                             "k1e", "k1r", "k2e", "k2r")]
    err = max_rel(got, want)  # measured ≤ 5.6e-9 (the fits agree to 3.7e-9)
    assert err <= 3e-8, f"law off by {err:.2e}: {got} vs {want}"
    w = np.linspace(1e-6, 3 * ref["w23"], 3001)
    e_q = max_rel(law.load(w), R.trilinear_load(ref, w))  # measured ≤ 2.8e-9
    assert e_q <= 2e-8, f"q(w) off by {e_q:.2e}"
    e_z = max_rel(np.array(law.zone_layers()), np.array(ref["zones"]))  # measured ≤ 3.7e-9
    assert e_z <= 2e-8, f"zone layer stiffnesses off by {e_z:.2e}"
    # the law inverts its own deflection
    q = np.linspace(1.0, 3 * law.q23, 500)
    e_i = max_rel(law.load(law.deflection(q)), q)  # measured 3e-16
    assert e_i <= 1e-13, e_i


@pytest.mark.parametrize("pad", PADS)
def test_applicability_limit_and_equivalent_rms_error(params, pad):
    """The 5 % applicability limit (docs/model.md section 2) and the equivalent law's rms
    error, found in the test from the reference law and the written-out curves."""
    v = params.variant(pad)
    law = R.trilinear(P, pad)

    def w_of(Pl):
        return R.pad_deflection(P, pad, Pl) + R.ballast_deflection(P, Pl)

    def excess(Pl):
        return abs(R.trilinear_load(law, w_of(Pl)) * T.d - Pl) / Pl - 0.05

    grid = np.geomspace(law["q23"] * T.d * 1.0001, 40 * law["q23"] * T.d, 5000)
    e = np.array([excess(x) for x in grid])
    b = int(np.argmin(e))  # first crossing above the best-fitting point
    i = b + int(np.nonzero(e[b:] > 0)[0][0])
    w_lim = w_of(brentq(excess, grid[i - 1], grid[i], xtol=1e-12))
    err = abs(v.w_limit / w_lim - 1)  # measured ≤ 1.4e-9
    assert err <= 1e-8, f"w_limit {v.w_limit} vs {w_lim} ({err:.2e})"
    assert applicability_limit(v.law, v.pad_curve, params.ballast, 0.10) > v.w_limit
    Pq = np.linspace(0, T.q_max, 2001)
    rms = np.sqrt(np.mean((R.trilinear_load(law, w_of(Pq)) * T.d - Pq) ** 2)) / T.q_max
    e_rms = abs(v.equivalent_rms_error / rms - 1)  # measured ≤ 3.2e-9
    assert e_rms <= 2e-8, f"rms error {v.equivalent_rms_error} vs {rms} ({e_rms:.2e})"
