"""Wheel–rail FRFs, Hertz contact (docs/model.md section 5), roughness PSDs and band
spectra (section 6).

References: the coupled equations as one linear system, the Hertz constant by the
potential-theory integrals of the elliptical contact (``reference.hertz_constant_ref``),
the roughness forms written out from the parameter file with closed-form band integrals,
adaptive quadrature.
"""
import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.track.hertz import contact_stiffness, hertz_constant
from railtrack.frequency.interaction import track_frfs, wheel_rail_frfs
from railtrack.frequency.receptance import rail_receptance
from railtrack.frequency.roughness import RationalPSD, TabulatedLevels, psd_from_spec, temporal_psd
from railtrack.frequency.spectra import band_rms, band_spectra, third_octave_bands
import reference as R
from reference import max_rel

P = R.read_toml()
T = R.Track(P)
C = P["contact"]
C_REF = R.hertz_constant_ref(C["wheel_radius"], C["rail_crown_radius"], C["E"], C["nu"])
K_H = 1.5 * C_REF ** (2 / 3) * T.Q ** (1 / 3)  # dF/dδ of F = C δ^1.5 at F = Q
RO = P["roughness"]
# EN 15610-style 1/3-octave table (dB re 1 µm) used for the tabulated form
LAM = np.array([0.25, 0.2, 0.16, 0.125, 0.1, 0.08, 0.063, 0.05, 0.04, 0.0315, 0.025])
LEV = np.array([15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2, -5.0])


def iec_bands(k_lo, k_hi):
    """IEC 61260-1 base-10 1/3-octave bands 1000·10^(k/10) Hz, k_lo ≤ k ≤ k_hi, written out."""
    c = 1000 * 10 ** (np.arange(k_lo, k_hi + 1) / 10)
    return c, c * 10 ** -0.05, c * 10 ** 0.05


def test_frfs_solve_the_coupled_equations(params):
    """track_frfs against wheel, contact and rail equations solved as one linear system per
    frequency, with the reference's contact stiffness, wheel mass and loss factor."""
    f = np.geomspace(5, 2000, 50)
    a_r = rail_receptance(params, "medium", f).alpha  # checked in test_receptance
    h = track_frfs(params, "medium", f)
    kc = K_H * (1 + 1j * C["eta"])
    worst = 0.0
    for i, fi in enumerate(f):
        w2 = (2 * np.pi * fi) ** 2
        # unknowns U, W, dQ: -M w² U = -dQ; dQ = kc (r + U - W); W = α_r dQ; r = 1
        A = np.array([[-T.M * w2, 0, 1], [-kc, kc, 1], [0, 1, -a_r[i]]])
        U, W, dQ = np.linalg.solve(A, [0, kc, 0])
        worst = max(worst, abs(h.wheel_displacement[i] / U - 1), abs(h.rail_displacement[i] / W - 1),
                    abs(h.contact_force[i] / dQ - 1))
    assert worst <= 1e-12, f"max relative error {worst:.2e}"  # measured 1e-14
    e_k = abs(h.contact_stiffness / K_H - 1)  # measured 1e-15
    assert e_k <= 1e-13, f"contact stiffness {h.contact_stiffness} vs {K_H}"


def test_frf_limits(params):
    """|H_u| → 1 at low frequency; far above, H_Q → k_H* and H_w → 0; a rigid wheel and
    contact make the rail take the whole roughness."""
    low = track_frfs(params, "medium", [0.2])
    e = abs(abs(low.wheel_displacement[0]) - 1)  # measured 1.4e-5
    assert e <= 7e-5, f"|H_u(0.2 Hz)| - 1 = {e:.2e}"
    high = track_frfs(params, "medium", [2e5])
    eq = abs(high.contact_force[0] / (K_H * (1 + 1j * C["eta"])) - 1)  # measured 3.4e-4
    ew = abs(high.rail_displacement[0])  # measured 3.4e-4
    assert eq <= 1.7e-3 and ew <= 1.7e-3, (eq, ew)
    f = np.geomspace(5, 700, 40)
    a_r = rail_receptance(params, "medium", f).alpha
    h = wheel_rail_frfs(f, a_r, 1e12, 1e16)
    er = np.max(np.abs(h.rail_displacement - 1))  # measured 1.3e-7
    assert er <= 7e-7, f"rigid wheel: max |H_w - 1| = {er:.2e}"


def test_paper_frf_features(params):
    """Paper, Figure 16: |H_u| peak near 44 Hz; |H_w| about 1 in the middle range."""
    f = np.linspace(20, 80, 601)
    h = track_frfs(params, "medium", f)
    peak = f[np.argmax(np.abs(h.wheel_displacement))]
    assert abs(peak - 44.0) <= 3.0, peak  # paper "about 44 Hz"; reached 44.0
    mid = np.abs(track_frfs(params, "medium", np.geomspace(100, 700, 30)).rail_displacement)
    # reached 0.79 … 1.20
    assert np.all((mid > 0.6) & (mid < 1.6)), (mid.min(), mid.max())


def test_hertz_constant():
    """Library (elliptic integrals, eccentricity by root finding) against the potential-theory
    integrals solved in the test, the sphere formula, and Hamrock & Brewe's curve fits."""
    E, nu = 210e9, 0.3
    # near-circular cases included: there the eccentricity equation cancels (the library was
    # 8.6e-6 off at R2/R1 − 1 = 1e-7 before it switched to the mean-curvature sphere)
    for R1, R2 in ((0.5, 0.3), (0.3, 0.5), (0.1, 0.5), (0.05, 0.5), (0.45, 0.45),
                   *((0.45, 0.45 * (1 + e)) for e in (1e-9, 1e-7, 3e-6, 9.9e-6, 1.1e-5, 1e-3))):
        got, ref = hertz_constant(R1, R2, E, nu), R.hertz_constant_ref(R1, R2, E, nu)
        # measured ≤ 1.6e-15 elliptical, ≤ 8.2e-12 just below the switch at 1e-5
        assert abs(got / ref - 1) <= 4e-11, (R1, R2, got, ref)
    E_star = E / (2 * (1 - nu ** 2))
    assert abs(hertz_constant(0.45, 0.45, E, nu) / (4 / 3 * E_star * np.sqrt(0.45)) - 1) <= 1e-14
    # Hamrock & Brewe (1983) curve fits for elliptical contacts: measured ≤ 3.0 %
    for Rx, Ry in ((0.3, 0.5), (0.1, 0.5), (0.05, 0.5)):
        k = 1.0339 * (Ry / Rx) ** 0.6360
        ell_e = 1.0003 + 0.5968 * Rx / Ry
        ell_f = 1.5277 + 0.6023 * np.log(Ry / Rx)
        Rc = 1 / (1 / Rx + 1 / Ry)
        delta = ell_f * (9 / (2 * ell_e * Rc) * (1 / (np.pi * k * 2 * E_star)) ** 2) ** (1 / 3)
        e = abs(hertz_constant(Rx, Ry, E, nu) / delta ** -1.5 - 1)
        assert e <= 0.04, f"Hamrock-Brewe {Rx}, {Ry}: {e:.3%}"


def test_contact_of_the_parameter_set(params):
    """C_c of the file's geometry and k_H = dF/dδ at the static load (central difference)."""
    e_c = abs(params.contact_constant / C_REF - 1)  # measured 1.6e-15
    assert e_c <= 1e-13, f"C_c {params.contact_constant} vs {C_REF}"
    d0 = (T.Q / C_REF) ** (2 / 3)
    h = 1e-4 * d0
    fd = C_REF * ((d0 + h) ** 1.5 - (d0 - h) ** 1.5) / (2 * h)
    k = float(contact_stiffness(params.contact_constant, params.load))
    assert abs(k / fd - 1) <= 2e-9, (k, fd)  # measured 4.2e-10 (difference truncation)
    assert abs(k / K_H - 1) <= 1e-13, (k, K_H)


def test_third_octave_bands():
    c, lo, hi = third_octave_bands(10, 1000)
    ref, ref_lo, ref_hi = iec_bands(-20, 0)
    assert max_rel(c, ref) <= 1e-14, c  # measured 2e-16
    assert max_rel(lo, ref_lo) <= 1e-14 and max_rel(hi, ref_hi) <= 1e-14
    assert len(c) == 21


def _written_rational(Omega):
    O2 = np.asarray(Omega) ** 2
    return RO["A"] * RO["Omega_c"] ** 2 / ((O2 + RO["Omega_r"] ** 2) * (O2 + RO["Omega_c"] ** 2))


@pytest.mark.parametrize("form", ["rational", "power", "power0", "tabulated"])
def test_roughness_band_integrals_closed_form(form):
    """Band mean square of each PSD form, through the library's band quadrature and the speed
    transformation S(ω) = S(ω/V)/V, against the closed-form integral over the band's
    wavenumbers ω/V (1/3-octave bands 10–4000 Hz at the file's speed)."""
    V = T.V
    c, lo, hi = iec_bands(-20, 6)  # 10–4000 Hz
    specs = {
        "rational": (dict(RO), lambda a, b: R.rational_band_integral(
            RO["A"], RO["Omega_c"], RO["Omega_r"], a, b), 6e-11),   # measured 1.2e-11
        "power": ({"model": "power", "A": 1e-8, "n": 3.0}, lambda a, b:
                  R.power_band_integral(1e-8, 3.0, 1.0, a, b), 1e-14),  # measured 7e-16
        "power0": ({"model": "power", "A": 2e-8, "n": 2.5, "Omega_0": 0.5}, lambda a, b:
                   R.power_band_integral(2e-8, 2.5, 0.5, a, b), 1e-14),
        # piecewise-constant PSD: 48 Gauss nodes across a jump in the band, measured 5.0e-3
        # (1259 Hz band, 0.04 dB); the PSD form itself is checked exactly below
        "tabulated": ({"model": "tabulated", "wavelength": LAM.tolist(), "level_db": LEV.tolist()},
                      lambda a, b: R.tabulated_band_integral(LAM, LEV, a, b), 2.5e-2),
    }
    spec, exact, tol = specs[form]
    psd = psd_from_spec(spec)
    rms = band_rms(lambda om: temporal_psd(psd, om, V), lo, hi)
    ref = np.sqrt([exact(2 * np.pi * a / V, 2 * np.pi * b / V) for a, b in zip(lo, hi)])
    err = max_rel(rms, ref)
    assert err <= tol, f"{form}: band rms off by {err:.2e}"
    # the PSD itself: adaptive quadrature with the band edges as break points, 10–4000 Hz
    Om_lo, Om_hi = 2 * np.pi * lo[0] / V, 2 * np.pi * hi[-1] / V
    x = np.arange(np.floor(10 * np.log10(2 * np.pi / Om_hi)) - 1,
                  np.ceil(10 * np.log10(2 * np.pi / Om_lo)) + 2)
    edges = np.sort((2 * np.pi / 10 ** (x / 10))[:, None] * 10.0 ** np.array([-0.05, 0.05]),
                    axis=None)
    pts = np.unique(np.clip(np.concatenate([[Om_lo, Om_hi], edges]), Om_lo, Om_hi))
    # (pieces narrower than rounding between the test's and the library's edges: midpoint rule)
    direct = sum(quad(psd, a, b, epsabs=0, epsrel=1e-12)[0] if b - a > 1e-9 * b
                 else psd((a + b) / 2) * (b - a) for a, b in zip(pts[:-1], pts[1:]))
    e_d = abs(direct / exact(Om_lo, Om_hi) - 1)  # measured ≤ 8.9e-16
    assert e_d <= 1e-14, f"{form}: PSD integral off by {e_d:.2e}"


def test_band_spectra_roughness_is_the_parameter_file_psd(params):
    """band_spectra's roughness_rms against the closed-form integral of the file's PSD."""
    V = T.V
    s = band_spectra(params, "medium")
    _, lo, hi = iec_bands(-20, 0)
    ref = np.sqrt([R.rational_band_integral(RO["A"], RO["Omega_c"], RO["Omega_r"],
                                            2 * np.pi * a / V, 2 * np.pi * b / V)
                   for a, b in zip(lo, hi)])
    err = max_rel(s.roughness_rms, ref)  # measured 2.7e-12
    assert err <= 1.5e-11, f"roughness band rms off by {err:.2e}"


def test_band_rms_against_direct_integration(params):
    """Contact-force band rms: Gauss–Legendre on all bands against adaptive quadrature of
    |H_Q|² S_r(ω) with H_Q built in the test (library α_r, reference wheel and contact) and
    the PSD written out."""
    V = T.V
    c, lo, hi = iec_bands(-20, 0)
    s = band_spectra(params, "medium")
    kc = K_H * (1 + 1j * C["eta"])
    worst = 0.0
    for i in (0, 7, 13, 20):
        def G(f):
            om = 2 * np.pi * f
            a_r = rail_receptance(params, "medium", [f]).alpha[0]
            hq = 1 / (-1 / (T.M * om ** 2) + a_r + 1 / kc)
            return abs(hq) ** 2 * _written_rational(om / V) / V * 2 * np.pi
        ref = np.sqrt(quad(G, lo[i], hi[i], epsabs=0, epsrel=1e-10, limit=200)[0])
        worst = max(worst, abs(s.contact_force_rms[i] / ref - 1))
    assert worst <= 1e-12, f"max relative error {worst:.2e}"  # measured 3.3e-16


def test_tabulated_levels_reproduce_their_band_levels():
    """A table's own band levels come back exactly: the PSD is constant in each exact band
    (centre 10^(x/10) m) and its integral over the band is the tabulated mean square."""
    psd = TabulatedLevels(tuple(LAM), tuple(LEV))
    worst = 0.0
    for lam, L in zip(LAM, LEV):
        Om = 2 * np.pi / 10 ** (np.rint(10 * np.log10(lam)) / 10)  # exact band centre
        ms = quad(psd, Om * 10 ** -0.05, Om * 10 ** 0.05, epsabs=0, epsrel=1e-12)[0]
        worst = max(worst, abs(10 * np.log10(ms / 1e-12) - L))
    assert worst <= 1e-13, f"largest level difference {worst:.2e} dB"  # measured 1.8e-15


def test_temporal_psd_keeps_the_variance():
    psd = RationalPSD(RO["A"], RO["Omega_c"], RO["Omega_r"])
    V = 44.4
    a = R.rational_band_integral(RO["A"], RO["Omega_c"], RO["Omega_r"], 1.0, 50.0)
    b = quad(lambda w: temporal_psd(psd, w, V), V * 1.0, V * 50.0, epsabs=0, epsrel=1e-12)[0]
    assert abs(b / a - 1) <= 1e-11, (a, b)  # measured 1e-15
    e = max_rel(psd(np.geomspace(0.01, 100, 50)), _written_rational(np.geomspace(0.01, 100, 50)))
    assert e <= 1e-14, e
