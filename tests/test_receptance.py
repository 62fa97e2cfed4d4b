"""Rail receptance (docs/model.md section 4): closed forms over the whole band, a
transfer-matrix second method, limits, passivity.

The references take their inputs from the parameter file itself (``reference.Track``,
``reference.trilinear``, ``reference.damping_factor``, ``reference.foundation``), not from
railtrack, so that a wrong foundation stiffness or damping factor cannot sit on both sides.
"""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from railtrack.track.damping import LAWS
from railtrack.track.equilibrium import equilibrium_of
from railtrack.errors import ParameterError
from railtrack.frequency.receptance import rail_receptance, receptance
import reference as R
from reference import beam_point_receptance, foundation, max_rel, transfer_matrix_receptance

P = R.read_toml()
T = R.Track(P)
F_BAND = np.geomspace(1, 5000, 1200)  # the whole band of the fits, log-spaced


def test_reference_inputs_are_the_parameter_file(params):
    """EI, m, ms from the file's numbers (ms: half a sleeper per bay)."""
    assert T.EI == 210e9 * 3038.3e-8 and T.ms == 268.0 / 2 / 0.577
    for name, ref in (("EI", T.EI), ("m", T.m), ("ms", T.ms), ("wheel_mass", T.M),
                      ("load", T.Q), ("speed", T.V)):
        got = getattr(params, name)
        assert abs(got / ref - 1) <= 1e-15, (name, got, ref)


def test_one_layer_closed_form():
    """A pad on a rigid base, undamped: 1/(8 EI β³) below cut-on, −(1+i)/(4 EI κ³) above."""
    f = F_BAND
    om = 2 * np.pi * f
    k = 80e6
    ones = np.ones(f.size)
    alpha = receptance(f, T.EI, T.m, 0.0, [(k, 1e30)], [], ones, ones)
    net = k - T.m * om ** 2
    ref = np.where(net > 0, 1 / (8 * T.EI * (np.abs(net) / (4 * T.EI)) ** 0.75),
                   -(1 + 1j) / (4 * T.EI * (np.abs(net) / T.EI) ** 0.75))
    err = max_rel(alpha, ref)  # measured 1e-15
    assert err <= 1e-13, f"max relative error {err:.2e} over 1-5000 Hz"


def test_two_layer_closed_form_undamped():
    """Paper's medium rigid parts with the sleeper layer, undamped, 1–5000 Hz."""
    kI, kII = 443.464e6, 96.681e6
    f_anti = np.sqrt((kI + kII) / T.ms) / (2 * np.pi)
    f = F_BAND[np.abs(F_BAND - f_anti) > 1]  # s(ω) has a pole at the sleeper anti-resonance
    om = 2 * np.pi * f
    ones = np.ones(f.size)
    alpha = receptance(f, T.EI, T.m, T.ms, [(kI, kII)], [], ones, ones)
    ref = beam_point_receptance((T.m * om ** 2 - foundation(om, kI, kII, T.ms)) / T.EI, T.EI)
    err = max_rel(alpha, ref)  # measured 9e-16
    assert err <= 1e-13, f"max relative error {err:.2e} over 1-5000 Hz"


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
@pytest.mark.parametrize("law", ["hysteretic", "viscous", "causal"])
def test_homogeneous_damped_closed_form_over_the_whole_band(params, pad, law):
    """The parameter set's homogeneous (inner-zone) track, 1–5000 Hz, against the one-zone
    closed form with the reference's own trilinear law, damping factors and foundation."""
    om = 2 * np.pi * F_BAND
    kI, kII = R.trilinear(P, pad)["zones"][0]
    s = foundation(om, kI, kII, T.ms, R.damping_factor(P, "pad", law, om, pad),
                   R.damping_factor(P, "ballast", law, om, pad))
    ref = beam_point_receptance((T.m * om ** 2 - s) / T.EI, T.EI)
    alpha = rail_receptance(params, pad, F_BAND, law, homogeneous=True).alpha
    rel = np.abs(alpha / ref - 1)
    # measured ≤ 7.3e-9 (the two bilinear fits agree to 2.5e-9)
    assert rel.max() <= 4e-8, (f"max relative error {rel.max():.2e} at "
                               f"{F_BAND[np.argmax(rel)]:.0f} Hz")


def test_homogeneous_track_resonances(params):
    """Cut-on frequencies s(ω) = mω² and the sleeper anti-resonance of the computed undamped
    receptance against their closed forms (paper's values: test_calibration)."""
    law = R.trilinear(P, "medium")
    kI, kII = law["zones"][0]
    m, ms = T.m, T.ms
    x = np.roots([m * ms, -(m * (kI + kII) + kI * ms), kI * kII])
    f_cut = np.sort(np.sqrt(x)) / (2 * np.pi)
    f_anti = np.sqrt((kI + kII) / ms) / (2 * np.pi)
    f = np.linspace(50, 700, 6501)  # 0.1 Hz grid
    a = np.abs(rail_receptance(params, "medium", f, "undamped",
                               homogeneous=True).alpha)
    lo, mid, hi = f < 160, (f > 160) & (f < 350), f > 350
    found = (f[lo][np.argmax(a[lo])], f[hi][np.argmax(a[hi])], f[mid][np.argmin(a[mid])])
    for got, ref in zip(found, (*f_cut, f_anti)):
        # grid 0.1 Hz: the peak sits within one grid step of the closed form
        assert abs(got - ref) <= 0.1, (found, f_cut, f_anti)


def _independent_zones(pad):
    """Zone stiffnesses from the reference's trilinear law, lengths l1, l2 from the library
    equilibrium (those are checked against the finite-difference beam in test_equilibrium)."""
    return R.trilinear(P, pad)["zones"]


@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
@pytest.mark.parametrize("law", ["hysteretic", "causal", "viscous", "undamped"])
def test_nonhomogeneous_against_transfer_matrix(params, pad, law):
    eq = equilibrium_of(params, pad)
    lengths = [eq.l1, eq.l2]
    zones = _independent_zones(pad)
    assert eq.n_active == 3
    f = np.geomspace(2, 5000, 60)
    if law == "undamped":
        f_anti = [np.sqrt((a + b) / T.ms) / (2 * np.pi) for a, b in zones]
        f = f[np.min(np.abs(f[:, None] - np.array(f_anti)), 1) > 2]
    r = rail_receptance(params, pad, f, law, equilibrium=eq)
    om = 2 * np.pi * f
    pf = R.damping_factor(P, "pad", law, om, pad)
    bf = R.damping_factor(P, "ballast", law, om, pad)
    ref = np.array([transfer_matrix_receptance(
        [(T.m * o ** 2 - foundation(o, kp, kb, T.ms, a, b)) / T.EI for kp, kb in zones],
        lengths, T.EI) for o, a, b in zip(om, pf, bf)])
    # the layer stiffnesses of the zones: library against the reference's own fits
    lib = np.array(eq.active_zones()[0])
    ez = max_rel(lib, np.array(zones))  # measured ≤ 3.7e-9
    assert ez <= 2e-8, f"zone stiffnesses differ by {ez:.2e}"
    # measured ≤ 6.2e-9 damped; undamped 9e-7 at 237 Hz, where the 3.7e-9 difference of
    # the stiffnesses is amplified near the sleeper anti-resonance
    tol = 5e-6 if law == "undamped" else 3e-8
    err = max_rel(r.alpha, ref)
    assert err <= tol, f"max relative error {err:.2e} (2-5000 Hz)"


@settings(max_examples=60, deadline=None)
@given(kp=st.lists(st.floats(1e7, 1e9), min_size=3, max_size=3),
       kb=st.lists(st.floats(1e7, 5e8), min_size=3, max_size=3),
       lengths=st.lists(st.floats(0.0, 2.0), min_size=2, max_size=2),
       f=st.floats(1.0, 3000.0), eta_p=st.floats(0.01, 1.0), eta_b=st.floats(0.01, 1.5))
def test_random_tracks_against_transfer_matrix(kp, kb, lengths, f, eta_p, eta_b):
    zones = list(zip(kp, kb))
    pf, bf = 1 + 1j * eta_p, 1 + 1j * eta_b
    a = receptance([f], T.EI, T.m, T.ms, zones, lengths, np.array([pf]), np.array([bf]))[0]
    om = 2 * np.pi * f
    ref = transfer_matrix_receptance(
        [(T.m * om ** 2 - foundation(om, p, b, T.ms, pf, bf)) / T.EI for p, b in zones],
        lengths, T.EI)
    err = abs(a / ref - 1)  # measured ≤ 8.1e-9 over 300 derandomised examples
    assert err <= 4e-8, f"relative error {err:.2e}"
    assert a.imag < 0  # damped passive point receptance


def test_equal_zones_reduce_to_homogeneous():
    f = F_BAND
    z = (400e6, 100e6)
    fac = np.full(f.size, 1 + 0.3j)
    one = receptance(f, T.EI, T.m, T.ms, [z], [], fac, fac)
    three = receptance(f, T.EI, T.m, T.ms, [z, z, z], [0.7, 0.3], fac, fac)
    om = 2 * np.pi * f
    ref = beam_point_receptance((T.m * om ** 2 - foundation(om, *z, T.ms, 1 + 0.3j, 1 + 0.3j))
                                / T.EI, T.EI)
    e3, e1 = max_rel(three, ref), max_rel(one, ref)  # measured 1e-14, 1e-15
    assert e3 <= 1e-12 and e1 <= 1e-12, f"three zones {e3:.2e}, one zone {e1:.2e}"


@pytest.mark.parametrize("law", [x for x in LAWS])
def test_damped_receptance_is_passive(params, law):
    """Im α < 0 at every frequency (a sign or conjugation error fails this)."""
    f = np.geomspace(0.5, 5000, 3000)
    for pad in ("soft", "medium", "stiff"):
        a = rail_receptance(params, pad, f, law).alpha
        assert np.all(np.isfinite(a))
        worst = np.max(a.imag / np.abs(a))
        assert worst < 0, f"{pad}: max Im α/|α| = {worst:.3g}"


def test_high_frequency_asymptote_is_the_free_beam(params):
    """Far above the resonances the sleeper decouples: α → -(1+i)/(4 EI κ³), κ⁴ = mω²/EI."""
    f = np.array([2e3, 5e3, 2e4])
    a = rail_receptance(params, "medium", f).alpha
    free = -(1 + 1j) / (4 * T.EI * ((T.m * (2 * np.pi * f) ** 2) / T.EI) ** 0.75)
    dev = np.abs(a / free - 1)  # measured 4.2e-2, 6.0e-3, 4.2e-4: falls like ω^-2
    assert dev[-1] < 2e-3 and np.all(np.diff(dev) < 0), dev


@pytest.mark.parametrize("bad", [[0.0], [-5.0], [np.nan], [np.inf], []])
def test_bad_frequencies(params, bad):
    with pytest.raises(ParameterError, match="frequency"):
        rail_receptance(params, "medium", bad)


def test_unknown_pad_and_law(params):
    with pytest.raises(ParameterError, match="soft, medium, stiff"):
        rail_receptance(params, "hard", [100.0])
    with pytest.raises(ParameterError, match="hysteretic, causal, viscous"):
        rail_receptance(params, "soft", [100.0], "coulomb")
