"""Wheel–rail FRFs, Hertz contact, roughness PSDs and band spectra."""
import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.hertz import contact_stiffness, hertz_constant
from railtrack.interaction import track_frfs, wheel_rail_frfs
from railtrack.receptance import rail_receptance
from railtrack.roughness import PowerLaw, RationalPSD, TabulatedLevels, temporal_psd
from railtrack.spectra import band_rms, band_spectra, third_octave_bands


def test_frfs_solve_the_coupled_equations(params):
    """Second method: wheel, contact and rail equations as one linear system per frequency."""
    f = np.geomspace(5, 2000, 50)
    a_r = rail_receptance(params, "medium", f).alpha
    kH, eta = 1.46e9, 0.05
    h = wheel_rail_frfs(f, a_r, params.wheel_mass, kH, eta)
    for i, fi in enumerate(f):
        w2 = (2 * np.pi * fi) ** 2
        kc = kH * (1 + 1j * eta)
        # unknowns U, W, dQ: -M w² U = -dQ; dQ = kc (r + U - W); W = α_r dQ; r = 1
        A = np.array([[-params.wheel_mass * w2, 0, 1], [-kc, kc, 1], [0, 1, -a_r[i]]])
        U, W, dQ = np.linalg.solve(A, [0, kc, 0])
        assert h.wheel_displacement[i] == pytest.approx(U, rel=1e-10)
        assert h.rail_displacement[i] == pytest.approx(W, rel=1e-10)
        assert h.contact_force[i] == pytest.approx(dQ, rel=1e-10)


def test_frf_limits(params):
    low = track_frfs(params, "medium", [0.2])
    assert abs(low.wheel_displacement[0]) == pytest.approx(1.0, abs=1e-3)
    # far above: the contact spring governs the force, the rail stops following
    high = track_frfs(params, "medium", [2e5])
    kH = high.contact_stiffness * (1 + 1j * high.eta_contact)
    assert abs(high.contact_force[0] / kH - 1) < 0.01
    assert abs(high.rail_displacement[0]) < 0.02
    # rigid, immovable wheel and rigid contact: the rail takes the whole roughness
    f = np.geomspace(5, 700, 40)
    a_r = rail_receptance(params, "medium", f).alpha
    h = wheel_rail_frfs(f, a_r, 1e12, 1e16)
    assert np.allclose(h.rail_displacement, 1.0, atol=1e-5)


def test_paper_frf_features(params):
    """Paper, Figure 16: |H_u| near 1 at low frequency with a peak near 44 Hz; |H_w| ~ 1 mid-band."""
    f = np.linspace(20, 80, 601)
    h = track_frfs(params, "medium", f)
    assert f[np.argmax(np.abs(h.wheel_displacement))] == pytest.approx(44.0, abs=3.0)
    mid = track_frfs(params, "medium", np.geomspace(100, 700, 30))
    assert np.all((np.abs(mid.rail_displacement) > 0.6) & (np.abs(mid.rail_displacement) < 1.6))


def test_hertz_constant():
    E, nu = 210e9, 0.3
    E_star = E / (2 * (1 - nu ** 2))
    R = 0.45
    # crossed cylinders of equal radius = a sphere of radius R on a plane
    assert hertz_constant(R, R, E, nu) == pytest.approx(4 / 3 * E_star * np.sqrt(R), rel=1e-12)
    # continuous as the radii separate
    assert hertz_constant(R, R * (1 + 1e-7), E, nu) == pytest.approx(
        hertz_constant(R, R, E, nu), rel=1e-5)
    # Hamrock & Brewe (1983) curve fits for elliptical contacts, good to a few per cent
    for Rx, Ry in ((0.3, 0.5), (0.1, 0.5), (0.05, 0.5)):
        k = 1.0339 * (Ry / Rx) ** 0.6360
        ell_e = 1.0003 + 0.5968 * Rx / Ry
        ell_f = 1.5277 + 0.6023 * np.log(Ry / Rx)
        Rc = 1 / (1 / Rx + 1 / Ry)
        delta = ell_f * (9 / (2 * ell_e * Rc) * (1 / (np.pi * k * 2 * E_star)) ** 2) ** (1 / 3)
        assert hertz_constant(Rx, Ry, E, nu) == pytest.approx(delta ** -1.5, rel=0.04)
    C = hertz_constant(0.5, 0.3, E, nu)
    assert 1.4e9 <= contact_stiffness(C, 1e5) <= 1.5e9  # the expected range


def test_third_octave_bands():
    c, lo, hi = third_octave_bands(10, 1000)
    assert c[0] == pytest.approx(10.0, rel=1e-12) and c[-1] == pytest.approx(1000.0, rel=1e-12)
    assert np.allclose(c[1:] / c[:-1], 10 ** 0.1) and np.allclose(hi / lo, 10 ** 0.1)
    assert np.allclose(np.sqrt(lo * hi), c)
    assert len(c) == 21


def test_band_rms_against_direct_integration(params):
    psd = RationalPSD(4.032e-7, 0.8246, 0.0206)
    V = params.speed
    c, lo, hi = third_octave_bands(10, 1000)
    s = band_spectra(params, "medium")
    for i in (0, 7, 13, 20):
        def G(f):
            h = track_frfs(params, "medium", [f]).contact_force[0]
            return abs(h) ** 2 * temporal_psd(psd, 2 * np.pi * f, V) * 2 * np.pi
        ref = np.sqrt(quad(G, lo[i], hi[i], epsabs=0, epsrel=1e-10, limit=200)[0])
        assert s.contact_force_rms[i] == pytest.approx(ref, rel=1e-6)
    # the roughness itself: band rms of a power law has a closed form
    pl = PowerLaw(1e-8, 3.0)
    rms = band_rms(lambda om: temporal_psd(pl, om, V), lo, hi)
    Om_lo, Om_hi = 2 * np.pi * lo / V, 2 * np.pi * hi / V
    exact = np.sqrt(1e-8 / 2 * (Om_lo ** -2 - Om_hi ** -2))
    assert np.allclose(rms, exact, rtol=1e-9)


def test_tabulated_levels_reproduce_their_band_levels():
    lam = np.array([0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.063, 0.05, 0.04, 0.0315, 0.025])
    lev = np.array([15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2, -5.0])
    psd = TabulatedLevels(tuple(lam), tuple(lev))
    for l, L in zip(lam[2:-2], lev[2:-2]):
        Om = 2 * np.pi / l
        ms = quad(psd, Om * 10 ** -0.05, Om * 10 ** 0.05, epsrel=1e-10)[0]
        assert 10 * np.log10(ms / 1e-12) == pytest.approx(L, abs=0.3)


def test_temporal_psd_keeps_the_variance():
    psd = RationalPSD(4.032e-7, 0.8246, 0.0206)
    V = 44.4
    a = quad(psd, 1.0, 50.0, epsrel=1e-12)[0]
    b = quad(lambda w: temporal_psd(psd, w, V), V * 1.0, V * 50.0, epsrel=1e-12)[0]
    assert b == pytest.approx(a, rel=1e-10)
