"""The reconstructed parameter set reaches the paper's published results.

The paper's numbers and the calibration's tolerances are written here (not read from
railtrack.frequency.calibration); the quantities are computed by the test's own references where
one exists (reference.trilinear for the fits and the equivalent law, the finite-difference
beam for w0), else by the library functions that other tests check independently.
Paper: Mazilu, Dumitriu, Răcănel, Materials 16(4) 1531 (2023); docs/model.md sections
1–5 (MODEL.md numbering).
"""
import json
import re
import shutil

import numpy as np
import pytest

from railtrack.frequency.causal import band_differences
from railtrack.track.equilibrium import equilibrium_of
from railtrack.errors import ParameterError
from railtrack.frequency.interaction import track_frfs
from railtrack.frequency.receptance import rail_receptance
from railtrack.track.parameters import load_parameters
import reference as R

P = R.read_toml()
T = R.Track(P)
PADS = ("soft", "medium", "stiff")

# --- the paper's published values (section 3 of the paper, Table 2, Figures 9, 12, 16) ---
PAPER_K1R_MEDIUM = 443.464e6   # N/m², rigid part of the medium pad
PAPER_K2R_MEDIUM = 96.681e6    # N/m², rigid part of the ballast
PAPER_W0 = {"soft": 1.465e-3, "medium": 1.352e-3, "stiff": 1.239e-3}  # m at 100 kN
PAPER_MAX_RMS = 0.0191         # "rms errors smaller than 1.91 %"
PAPER_RESONANCE = 44.0         # Hz, wheel on track (Figure 16, "about 44 Hz")
PAPER_HOMOGENEOUS = (91.0, 482.0, 240.0)  # Hz: two peaks, anti-resonance (Figure 12, read off)
# --- the calibration's tolerances (issue targets; models/README.md) ---
TOL_RIGID = 1e-3      # k1r, k2r within 0.1 %
TOL_W0 = 5e-3         # w0 within 0.5 %
TOL_RESONANCE = 3.0   # Hz
TOL_HOMOGENEOUS = 0.02  # read off a plot: 2 %


def test_paper_values_are_used_verbatim(params):
    assert P["sleeper"]["bay"] == 0.577 and P["sleeper"]["mass"] == 268.0
    assert P["operation"]["load"] == 1e5 and P["operation"]["speed_kmh"] == 160.0
    assert P["fit"]["q_max"] == 50e3
    assert (params.d, params.sleeper_mass, params.load, params.q_max) == (0.577, 268.0, 1e5, 50e3)
    assert abs(params.speed / (160 / 3.6) - 1) <= 1e-15
    from railtrack.frequency.calibration import PAPER  # the calibration code aims at the same numbers
    assert (PAPER["k1r_medium"], PAPER["k2r_medium"], PAPER["w0"], PAPER["max_rms_error"],
            PAPER["resonance_hz"]) == (PAPER_K1R_MEDIUM, PAPER_K2R_MEDIUM, PAPER_W0,
                                       PAPER_MAX_RMS, PAPER_RESONANCE)


def test_rigid_parts_of_the_medium_pad_and_ballast():
    law = R.trilinear(P, "medium")
    e1 = law["k1r"] / PAPER_K1R_MEDIUM - 1  # reached −1.1e-5
    e2 = law["k2r"] / PAPER_K2R_MEDIUM - 1  # reached −1.4e-10
    assert abs(e1) <= TOL_RIGID and abs(e2) <= TOL_RIGID, (law["k1r"], law["k2r"])


@pytest.mark.parametrize("pad", PADS)
def test_static_rail_displacement_under_100_kN(params, pad):
    """w0 by the finite-difference beam on the reference law, and the library's, against the
    paper; both below the 5 % applicability limit."""
    law = R.trilinear(P, pad)

    def q(w):
        return R.trilinear_load(law, w), np.where(
            w < law["w12"], law["k1"], np.where(w < law["w23"], law["k2"], law["k3"]))

    w_fd = R.fd_equilibrium(q, T.EI, T.Q)[1][0]
    eq = equilibrium_of(params, pad)
    for w0 in (w_fd, eq.w0):  # reached −1.4e-4, +7e-5, +6e-5 (soft, medium, stiff)
        assert abs(w0 / PAPER_W0[pad] - 1) <= TOL_W0, (pad, w0, PAPER_W0[pad])
    assert eq.w0 < params.variant(pad).w_limit


@pytest.mark.parametrize("pad", PADS)
def test_fit_errors_within_the_paper_bound(params, pad):
    """Bilinear fits (reference's own fit) and the equivalent law: rms ≤ 1.91 % of q_max."""
    law = R.trilinear(P, pad)
    assert law["rms_pad"] <= PAPER_MAX_RMS and law["rms_ballast"] <= PAPER_MAX_RMS, law
    Pq = np.linspace(0, T.q_max, 2001)
    w = R.pad_deflection(P, pad, Pq) + R.ballast_deflection(P, Pq)
    rms = np.sqrt(np.mean((R.trilinear_load(law, w) * T.d - Pq) ** 2)) / T.q_max
    assert rms <= PAPER_MAX_RMS, rms  # reached 1.49 %, 1.48 %, 1.36 %


def test_pad_limits_differ_in_the_elastic_part():
    """The paper's finding: the limits differ mostly in the elastic part (ratio ≥ 2), little in
    the rigid one (within ±15 % of the medium pad)."""
    s, m, t = (R.trilinear(P, p) for p in PADS)
    assert t["k1e"] / s["k1e"] >= 2, t["k1e"] / s["k1e"]  # reached 2.70
    for x in (s, t):
        assert abs(x["k1r"] / m["k1r"] - 1) <= 0.15, x["k1r"] / m["k1r"]  # +0.9 %, +1.3 %
    Q = 50e3
    u = [R.pad_deflection(P, p, Q) for p in PADS]
    assert u[0] > u[1] > u[2] and 0.2e-3 < u[2] and u[0] < 1e-3, u  # 0.56, 0.45, 0.35 mm


def test_wheel_on_track_resonance(params):
    """Peak of |H_u| (hysteretic damping) on a 0.01 Hz grid: paper about 44 Hz."""
    f = np.arange(30.0, 60.0, 0.01)
    h = track_frfs(params, "medium", f)
    peak = f[np.argmax(np.abs(h.wheel_displacement))]
    assert abs(peak - PAPER_RESONANCE) <= TOL_RESONANCE, peak  # reached 44.00


def test_homogeneous_track_resonances_match_the_paper():
    """Cut-on frequencies and sleeper anti-resonance of the homogeneous track with the
    medium pad's rigid parts: closed forms from the reference law (reached 91, 487, 243 Hz)."""
    kI, kII = R.trilinear(P, "medium")["zones"][0]
    x = np.roots([T.m * T.ms, -(T.m * (kI + kII) + kI * T.ms), kI * kII])
    f_cut = np.sort(np.sqrt(x)) / (2 * np.pi)
    f_anti = np.sqrt((kI + kII) / T.ms) / (2 * np.pi)
    got = (*f_cut, f_anti)
    for g, p in zip(got, PAPER_HOMOGENEOUS):
        assert abs(g / p - 1) <= TOL_HOMOGENEOUS, (got, PAPER_HOMOGENEOUS)


@pytest.mark.parametrize("pad", PADS)
def test_static_receptance_is_the_slope_of_the_static_curve(params, pad):
    """docs/model.md section 8: at ω → 0 the receptance is dw0/dQ of the nonlinear static
    solution (central difference ±50 N); the causal law (static factor 1) tends to it
    linearly in f."""
    dQ = 50.0
    slope = (equilibrium_of(params, pad, T.Q + dQ).w0 - equilibrium_of(params, pad, T.Q - dQ).w0) \
        / (2 * dQ)
    a0 = rail_receptance(params, pad, [1e-4], "undamped").alpha[0]
    e0 = abs(a0 / slope - 1)  # measured ≤ 1.3e-8 (difference and Newton tolerance)
    assert e0 <= 6e-8, f"α(1e-4 Hz) = {a0} vs dw0/dQ = {slope} ({e0:.2e})"
    e = [abs(rail_receptance(params, pad, [f], "causal").alpha[0] / a0 - 1) for f in (1e-4, 1e-5)]
    # measured 1.7e-6 and 1.7e-7: the causal law's first-order term iω Σ g τ
    assert e[1] <= 8.5e-7 and abs(e[0] / e[1] / 10 - 1) <= 1e-3, e


def test_causal_band_differences_within_bound(params):
    """Recomputed from the stored laws: within 3 dB in every band 25–630 Hz (the issue's
    bound; README: worst 2.51 dB), and equal to the stored calibration record."""
    doc = json.loads(params.causal_path.read_text())
    for pad in PADS:
        centre, diff = band_differences(params, pad)
        sel = (centre > 24) & (centre < 640)
        worst = max(np.abs(d[sel]).max() for d in diff.values())
        assert worst <= 3.0, (pad, worst)  # reached 2.51, 2.50, 2.46 dB
        rec = doc["variants"][pad]["record"]["difference_db"]
        dev = max(np.max(np.abs(np.array(rec[q]) - d)) for q, d in diff.items())
        assert dev <= 8e-8, f"{pad}: stored record differs by {dev:.2e} dB"  # measured 1.6e-8


def test_bad_parameter_files(tmp_path, params):
    with pytest.raises(ParameterError, match="cannot read parameter file .*missing.toml"):
        load_parameters(tmp_path / "missing.toml")
    text = open(params.source).read()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("mass = 268.0", "mass = -268.0"))
    with pytest.raises(ParameterError, match=r"sleeper.mass must be finite and > 0 kg, got -268"):
        load_parameters(bad)
    bad.write_text(re.sub(r"delta = [0-9.e-]+", 'delta = "thin"', text, count=1))
    with pytest.raises(ParameterError, match="pad.soft.delta must be a number m, got 'thin'"):
        load_parameters(bad)
    bad.write_text(text.replace("samples = 201", "samples = 20.5"))
    with pytest.raises(ParameterError, match=r"fit.samples must be an integer >= 8, got 20.5"):
        load_parameters(bad)
    bad.write_text(text.replace("[wheel]\n", "[wheelx]\n"))
    with pytest.raises(ParameterError, match="missing 'wheel'"):
        load_parameters(bad)
    bad.write_text(text + "\n[[[")
    with pytest.raises(ParameterError, match="is not valid TOML"):
        load_parameters(bad)
    # a changed loss factor makes the stored causal calibration stale: using it is refused
    # (reading the set is not: the hysteretic model does not depend on the causal laws)
    (tmp_path / "causal.json").write_text(params.causal_path.read_text())
    bad.write_text(text.replace("eta = 0.25", "eta = 0.3"))
    stale = load_parameters(bad)
    with pytest.raises(ParameterError, match="rerun 'railtrack calibrate-causal --write'"):
        stale.layer_damping("medium")[0].factor("causal", np.array([100.0]))


def test_calibration_reruns_from_a_perturbed_start(tmp_path, params, capsys):
    """`railtrack calibrate --write` on a copy with perturbed inputs finds the same values
    (measured: C_H 3.6e-10, pads ≤ 1.6e-4 relative, wheel mass 0.008 kg)."""
    from railtrack.cli import main
    models = tmp_path / "models"
    shutil.copytree(params.causal_path.parent, models)
    path = models / "uic60_cfr.toml"
    text = path.read_text()
    text = re.sub(r"C_H = [0-9.e+]+", "C_H = 1.2e9", text)
    text = re.sub(r"\[wheel\]\nmass = [0-9.]+", "[wheel]\nmass = 1150.0", text)
    path.write_text(text)
    assert main(["calibrate", "--write", "--params", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["all_ok"]
    new = load_parameters(path, causal=False)
    assert abs(new.ballast.C_H / params.ballast.C_H - 1) <= 2e-9, new.ballast.C_H
    assert abs(new.wheel_mass - params.wheel_mass) <= 0.04, new.wheel_mass
    for name in ("soft", "stiff"):
        a, b = getattr(new, name), getattr(params, name)
        dev = max(abs(a.K_r / b.K_r - 1), abs(a.delta / b.delta - 1), abs(a.Q_c / b.Q_c - 1))
        assert dev <= 8e-4, f"{name}: curve parameters differ by {dev:.2e}"
    # the stored causal laws are now stale, and say so when they are used
    with pytest.raises(ParameterError, match="calibrate-causal"):
        load_parameters(path).check_causal()
