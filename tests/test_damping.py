"""Damping laws of the layers (docs/model.md sections 4 and 7): each law's factor K*/K
against its closed form written from the parameter file and models/causal.json, over
0.1 Hz – 5 kHz; the causal law against a second method (the Fourier transform of its
relaxation function); the Maxwell fit against the constant-Q target."""
import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.track.damping import LAWS, LayerDamping, Maxwell, fit_maxwell
from railtrack.errors import ParameterError
import reference as R
from reference import max_rel

P = R.read_toml()
CAUSAL = R.read_causal()
OMEGA = 2 * np.pi * np.geomspace(0.1, 5000, 2000)


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
@pytest.mark.parametrize("law", [*LAWS, "undamped"])
def test_layer_factors_are_their_closed_forms(params, pad, law):
    """hysteretic 1 + iη; viscous 1 + iη f/f_v; causal g0 + Σ g_k iωτ_k/(1 + iωτ_k)."""
    for layer, lib in zip(("pad", "ballast"), params.layer_damping(pad)):
        got = lib.factor(law, OMEGA)
        ref = R.damping_factor(P, layer, law, OMEGA, pad, CAUSAL)
        err = max_rel(got, ref)  # measured ≤ 2.2e-16
        assert err <= 1e-14, f"{layer} {law}: factor off by {err:.2e}"
        assert got.shape == OMEGA.shape


def test_viscous_loss_factor_is_eta_at_f_viscous(params):
    pd, bd = params.layer_damping("medium")
    for lib, layer in ((pd, "pad"), (bd, "ballast")):
        f_v = P["damping"][layer]["f_viscous"]
        z = lib.factor("viscous", np.array([2 * np.pi * f_v]))[0]
        assert abs(z.imag / z.real / P["damping"][layer]["eta"] - 1) <= 1e-14, z


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_causal_law_is_the_transform_of_its_relaxation_function(params, pad):
    """Second method: K*(ω)/K = iω ∫₀^∞ G(t) e^{−iωt} dt with the relaxation function
    G(t) = g0 + Σ g_k e^{−t/τ_k} (quadrature, branch by branch; g0 gives g0 exactly)."""
    for layer, lib in zip(("pad", "ballast"), params.layer_damping(pad)):
        c = CAUSAL["variants"][pad][layer]
        for f in (0.1, 10.0, 100.0, 1000.0, 5000.0):
            w = 2 * np.pi * f
            z = c["g0"]
            for g, tau in zip(c["g"], c["tau"]):
                T = 60 * tau  # e^-60: the tail is below rounding
                kw = dict(wvar=w, epsabs=0, epsrel=1e-12, limit=400)
                re = quad(lambda t: np.exp(-t / tau), 0, T, weight="cos", **kw)[0]
                im = -quad(lambda t: np.exp(-t / tau), 0, T, weight="sin", **kw)[0]
                z = z + g * 1j * w * (re + 1j * im)
            got = lib.factor("causal", np.array([w]))[0]
            err = abs(got / z - 1)  # measured ≤ 1.1e-15
            assert err <= 5e-15, f"{pad} {layer} at {f} Hz: {got} vs {z} ({err:.2e})"
        # static factor 1: slow deflections follow the static equilibrium
        assert lib.factor("causal", np.array([0.0]))[0] == 1.0


def test_maxwell_fit_follows_the_constant_q_target():
    """fit_maxwell(η) against (1 + iη)(ω/ω_c)^(2 arctan(η)/π) written out, over its band."""
    eta, f_lo, f_hi = 0.05, 10.0, 1000.0
    m = fit_maxwell(eta, f_lo, f_hi, 10)
    f = np.geomspace(f_lo, f_hi, 200)
    z = m.factor(2 * np.pi * f)
    target = (1 + 1j * eta) * (f / np.sqrt(f_lo * f_hi)) ** (2 * np.arctan(eta) / np.pi)
    err = max_rel(z, target)  # measured 1.6e-4
    assert err <= 8e-4, f"max relative error {err:.2e}"
    loss = z.imag / z.real
    e_eta = np.max(np.abs(loss / eta - 1))  # measured 3.2e-3
    assert e_eta <= 0.016, f"loss factor off by {e_eta:.2%}"
    assert all(g >= 0 for g in m.g) and m.g0 > 0


def test_bad_damping_input():
    with pytest.raises(ParameterError, match="g0 must be > 0"):
        Maxwell(1.0, (-1.0,), (1e-3,))
    with pytest.raises(ParameterError, match="equal length"):
        Maxwell(1.0, (1.0, 2.0), (1e-3,))
    with pytest.raises(ParameterError, match="loss factor eta"):
        LayerDamping(-0.1)
    with pytest.raises(ParameterError, match="hysteretic, causal, viscous"):
        LayerDamping(0.1).factor("coulomb", OMEGA)
    with pytest.raises(ParameterError, match="calibrate-causal"):
        LayerDamping(0.1).factor("causal", OMEGA)
