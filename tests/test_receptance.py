"""Rail receptance: closed forms, a transfer-matrix second method, limits, passivity."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from railtrack.damping import LAWS
from railtrack.equilibrium import equilibrium_of
from railtrack.errors import ParameterError
from railtrack.receptance import foundation_stiffness, rail_receptance, receptance
from reference import transfer_matrix_receptance


def closed_form_infinite_beam(f, EI, m, k):
    """Undamped point receptance of an infinite beam on a real foundation stiffness k(ω).

    Below cut-on 1/(8 EI β³), β⁴ = (k - mω²)/(4EI); above, -(1 + i)/(4 EI κ³),
    κ⁴ = (mω² - k)/EI (outgoing waves for exp(+iωt)).
    """
    w2 = (2 * np.pi * f) ** 2
    net = k - m * w2
    below = 1 / (8 * EI * (np.abs(net) / (4 * EI)) ** 0.75)
    above = -(1 + 1j) / (4 * EI * (np.abs(net) / EI) ** 0.75)
    return np.where(net > 0, below, above)


def test_one_layer_closed_form(params):
    f = np.geomspace(1, 3000, 300)
    k = 80e6
    ones = np.ones(f.size)
    # one layer = a pad on a rigid base: infinite ballast stiffness, no sleeper inertia
    alpha = receptance(f, params.EI, params.m, 0.0, [(k, 1e30)], [], ones, ones)
    assert np.allclose(alpha, closed_form_infinite_beam(f, params.EI, params.m, k), rtol=1e-9)


def test_two_layer_closed_form(params):
    f = np.geomspace(1, 3000, 400)
    kI, kII = 443.464e6, 96.681e6
    f = f[np.abs(f - 242.68) > 1]  # skip the sleeper anti-resonance pole of s(ω)
    ones = np.ones(f.size)
    alpha = receptance(f, params.EI, params.m, params.ms, [(kI, kII)], [], ones, ones)
    s = foundation_stiffness(2 * np.pi * f, kI, kII, params.ms, 1.0, 1.0).real
    assert np.allclose(alpha, closed_form_infinite_beam(f, params.EI, params.m, s), rtol=1e-9)


def test_homogeneous_track_resonances_match_the_paper(params):
    """Cut-on frequencies s(ω) = mω² and the sleeper anti-resonance (paper: 91, 482, 240 Hz)."""
    eq = equilibrium_of(params, "medium")
    kI, kII = eq.zones[0]
    assert kI == pytest.approx(443.464e6, rel=1e-3) and kII == pytest.approx(96.681e6, rel=1e-3)
    m, ms = params.m, params.ms
    x = np.roots([m * ms, -(m * (kI + kII) + kI * ms), kI * kII])
    f_cut = np.sort(np.sqrt(x)) / (2 * np.pi)
    f_anti = np.sqrt((kI + kII) / ms) / (2 * np.pi)
    assert f_cut == pytest.approx([91.0, 482.0], rel=0.02)
    assert f_anti == pytest.approx(240.0, rel=0.02)
    # and the computed undamped receptance peaks there and dips at the anti-resonance
    f = np.linspace(50, 700, 6501)
    a = np.abs(rail_receptance(params, "medium", f, "undamped", homogeneous=True).alpha)
    lo, mid, hi = f < 160, (f > 160) & (f < 350), f > 350
    assert f[lo][np.argmax(a[lo])] == pytest.approx(f_cut[0], abs=0.2)
    assert f[hi][np.argmax(a[hi])] == pytest.approx(f_cut[1], abs=0.2)
    assert f[mid][np.argmin(a[mid])] == pytest.approx(f_anti, abs=0.5)


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
@pytest.mark.parametrize("law", ["hysteretic", "causal", "viscous", "undamped"])
def test_nonhomogeneous_against_transfer_matrix(params, pad, law):
    eq = equilibrium_of(params, pad)
    zones, lengths = eq.active_zones()
    f = np.geomspace(2, 5000, 60)
    f = f[np.abs(f - 242.68) > 2] if law == "undamped" else f
    r = rail_receptance(params, pad, f, law, equilibrium=eq)
    for fi, a, pf, bf in zip(f, r.alpha, r.pad_factor, r.ballast_factor):
        om = 2 * np.pi * fi
        lams = [(params.m * om ** 2 - foundation_stiffness(om, kp, kb, params.ms, pf, bf)) / params.EI
                for kp, kb in zones]
        ref = transfer_matrix_receptance(lams, lengths, params.EI)
        assert abs(a / ref - 1) < 1e-6, (fi, a, ref)


@settings(max_examples=60, deadline=None)
@given(kp=st.lists(st.floats(1e7, 1e9), min_size=3, max_size=3),
       kb=st.lists(st.floats(1e7, 5e8), min_size=3, max_size=3),
       lengths=st.lists(st.floats(0.0, 2.0), min_size=2, max_size=2),
       f=st.floats(1.0, 3000.0), eta_p=st.floats(0.01, 1.0), eta_b=st.floats(0.01, 1.5))
def test_random_tracks_against_transfer_matrix(params, kp, kb, lengths, f, eta_p, eta_b):
    zones = list(zip(kp, kb))
    pf, bf = np.array([1 + 1j * eta_p]), np.array([1 + 1j * eta_b])
    a = receptance([f], params.EI, params.m, params.ms, zones, lengths, pf, bf)[0]
    om = 2 * np.pi * f
    lams = [(params.m * om ** 2 - foundation_stiffness(om, p, b, params.ms, pf[0], bf[0])) / params.EI
            for p, b in zones]
    assert abs(a / transfer_matrix_receptance(lams, lengths, params.EI) - 1) < 1e-6
    assert a.imag <= 0  # damped passive point receptance


def test_equal_zones_reduce_to_homogeneous(params):
    f = np.geomspace(1, 5000, 300)
    z = (400e6, 100e6)
    fac = np.full(f.size, 1 + 0.3j)
    one = receptance(f, params.EI, params.m, params.ms, [z], [], fac, fac)
    three = receptance(f, params.EI, params.m, params.ms, [z, z, z], [0.7, 0.3], fac, fac)
    assert np.allclose(three, one, rtol=1e-10)


@pytest.mark.parametrize("law", [x for x in LAWS])
def test_damped_receptance_is_passive(params, law):
    f = np.geomspace(0.5, 5000, 3000)
    for pad in ("soft", "medium", "stiff"):
        a = rail_receptance(params, pad, f, law).alpha
        assert np.all(a.imag <= 0)
        assert np.all(np.isfinite(a))


def test_high_frequency_asymptote_is_the_free_beam(params):
    """Far above the resonances the sleeper decouples: α → -(1+i)/(4 EI κ³), κ⁴ = mω²/EI."""
    f = np.array([2e3, 5e3, 2e4])
    a = rail_receptance(params, "medium", f).alpha
    free = -(1 + 1j) / (4 * params.EI * ((params.m * (2 * np.pi * f) ** 2) / params.EI) ** 0.75)
    dev = np.abs(a / free - 1)
    assert dev[-1] < 2e-3 and np.all(np.diff(dev) < 0)


@pytest.mark.parametrize("bad", [[0.0], [-5.0], [np.nan], [np.inf], []])
def test_bad_frequencies(params, bad):
    with pytest.raises(ParameterError, match="frequency"):
        rail_receptance(params, "medium", bad)


def test_unknown_pad_and_law(params):
    with pytest.raises(ParameterError, match="soft, medium, stiff"):
        rail_receptance(params, "hard", [100.0])
    with pytest.raises(ParameterError, match="hysteretic, causal, viscous"):
        rail_receptance(params, "soft", [100.0], "coulomb")
