"""Any static wheel load in the frequency domain (issue 11 item 1): receptance, FRFs, spectra.

Second methods: the finite-difference nonlinear beam of ``reference.py`` for w0(load) and
the zone layout, a transfer-matrix receptance on the layout the FD beam gives, the Hertz
law differentiated numerically for the contact stiffness.
"""
import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.cli import main
from railtrack.track.equilibrium import equilibrium_of
from railtrack.frequency.interaction import track_frfs
from railtrack.frequency.receptance import foundation_stiffness, rail_receptance
from railtrack.frequency.roughness import psd_from_spec, temporal_psd
from railtrack.frequency.spectra import band_spectra, third_octave_bands
from reference import fd_equilibrium, transfer_matrix_receptance

# one, two and three zones: 20 kN (all elastic), 35.8 kN stiff (no inner zone), 40-120 kN
CASES = [("medium", 2e4), ("stiff", 3.58e4), ("medium", 4e4), ("soft", 5e4), ("medium", 1.2e5)]


def fd_layout(params, pad, Q):
    """FD beam under Q: w0 and the zones present with their lengths (from the FD profile)."""
    law = params.variant(pad).law
    k1, k2, k3 = law.slopes

    def q(w):
        return law.load(w), np.where(w < law.w12, k1, np.where(w < law.w23, k2, k3))

    x, w = fd_equilibrium(q, params.EI, Q)
    inner, middle, outer = law.zone_layers()
    zones, ends = [], []
    if w[0] >= law.w23:
        zones.append(inner)
        ends.append(np.interp(-law.w23, -w, x))
    if w[0] >= law.w12:
        zones.append(middle)
        ends.append(np.interp(-law.w12, -w, x))
    zones.append(outer)
    return w[0], zones, np.diff(np.concatenate([[0.0], ends]))


def test_the_parameter_sets_load_reproduces_todays_results(params):
    f = np.linspace(5, 700, 30)
    Q = params.load
    for law in ("hysteretic", "causal"):
        assert np.array_equal(rail_receptance(params, "medium", f, law, load=Q).alpha,
                              rail_receptance(params, "medium", f, law).alpha)
        a, b = track_frfs(params, "medium", f, law, load=Q), track_frfs(params, "medium", f, law)
        assert np.array_equal(a.contact_force, b.contact_force)
        assert a.contact_stiffness == b.contact_stiffness
    a, b = band_spectra(params, "stiff", load=Q), band_spectra(params, "stiff")
    for name in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


@pytest.mark.parametrize("pad,Q", CASES)
def test_w0_and_zones_against_the_finite_difference_beam(params, pad, Q):
    eq = equilibrium_of(params, pad, Q)
    w0, zones, lengths = fd_layout(params, pad, Q)
    err = abs(eq.w0 / w0 - 1)
    assert err < 9e-6, f"w0 {eq.w0} vs FD {w0}: relative difference {err:.2e}"  # measured 1.8e-6
    got_zones, got_lengths = eq.active_zones()
    assert got_zones == zones
    dl = np.max(np.abs(got_lengths - lengths), initial=0.0)
    assert dl < 5e-6, f"zone lengths differ from the FD crossings by {dl:.2e} m"  # 1.1e-6


@pytest.mark.parametrize("pad,Q", CASES)
def test_receptance_at_a_load_against_transfer_matrices_on_the_fd_layout(params, pad, Q):
    _, zones, lengths = fd_layout(params, pad, Q)
    f = np.geomspace(5, 2000, 40)
    r = rail_receptance(params, pad, f, load=Q)
    worst = 0.0
    for fi, a, pf, bf in zip(f, r.alpha, r.pad_factor, r.ballast_factor):
        om = 2 * np.pi * fi
        lams = [(params.m * om ** 2 - foundation_stiffness(om, kp, kb, params.ms, pf, bf))
                / params.EI for kp, kb in zones]
        worst = max(worst, abs(a / transfer_matrix_receptance(lams, lengths, params.EI) - 1))
    assert worst < 1.5e-5, f"max relative difference {worst:.2e}"  # measured 2.9e-6 (FD layout)


def test_frfs_and_spectra_at_a_light_load(params):
    """Contact at the Hertz stiffness of the load; one band against quadrature of an
    independent chain (FD layout, transfer matrix, numerical Hertz derivative)."""
    Q, pad = 3e4, "medium"
    C = params.contact_constant
    d0 = (Q / C) ** (2 / 3)
    h = 1e-6 * d0
    kH = C * ((d0 + h) ** 1.5 - (d0 - h) ** 1.5) / (2 * h)
    frf = track_frfs(params, pad, [100.0], load=Q)
    assert frf.contact_stiffness == pytest.approx(kH, rel=1e-8, abs=0)
    _, zones, lengths = fd_layout(params, pad, Q)
    pd, bd = params.layer_damping(pad)
    Mw, eta = params.wheel_mass, params.eta_contact

    def G(f):
        om = 2 * np.pi * f
        lams = [(params.m * om ** 2 - foundation_stiffness(
            om, kp, kb, params.ms, 1 + 1j * pd.eta, 1 + 1j * bd.eta)) / params.EI
            for kp, kb in zones]
        a = transfer_matrix_receptance(lams, lengths, params.EI)
        hq = 1 / (-1 / (Mw * om ** 2) + a + 1 / (kH * (1 + 1j * eta)))
        return abs(hq) ** 2 * temporal_psd(psd_from_spec(params.roughness), om, params.speed) \
            * 2 * np.pi

    s = band_spectra(params, pad, load=Q)
    c, lo, hi = third_octave_bands(10, 1000)
    for i in (4, 12, 18):
        ref = np.sqrt(quad(G, lo[i], hi[i], epsabs=0, epsrel=1e-9, limit=200)[0])
        err = abs(s.contact_force_rms[i] / ref - 1)
        assert err < 2e-12, f"band {c[i]:.0f} Hz: relative difference {err:.2e}"  # measured 4.8e-13


def test_cli_load_options(capsys, params):
    import json
    code = main(["receptance", "--pad", "medium", "--fmin", "10", "--fmax", "700", "--n", "4",
                 "--load", "30000", "--json"])
    out, _ = capsys.readouterr()
    assert code == 0
    doc = json.loads(out)
    ref = rail_receptance(params, "medium", doc["f"], load=3e4).alpha
    assert np.array_equal(np.array(doc["real"]) + 1j * np.array(doc["imag"]), ref)
    for cmd in (["frf", "--fmin", "10", "--fmax", "20", "--n", "2"], ["spectrum"],
                ["receptance", "--fmin", "10", "--fmax", "20", "--n", "2"]):
        code = main(cmd + ["--pad", "soft", "--load", "4e5", "--json"])
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err.startswith("railtrack: error: load 400000 N") and "applicability limit" in err
        code = main(cmd + ["--pad", "soft", "--load", "-1"])
        out, err = capsys.readouterr()
        assert code == 2 and "load must be finite and > 0 N" in err
