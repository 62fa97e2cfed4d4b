"""Several wheels on one rail: coupled FRFs, band spectra per wheel and the CLI (issue 13 items 5, 6).

Second methods: the wheel, contact and rail equations of all wheels as one plain linear
system per frequency; band spectra from the cross-spectral matrix of the delayed
roughness, integrated by adaptive quadrature; limits (one wheel, wheels far apart).
"""
import json

import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.frequency.bogie import bogie_band_spectra, bogie_frfs, level_changes
from railtrack.cli import main
from railtrack.track.hertz import contact_stiffness
from railtrack.frequency.interaction import track_frfs
from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance
from railtrack.frequency.receptance import rail_receptance
from railtrack.frequency.roughness import psd_from_spec, temporal_psd
from railtrack.frequency.spectra import QUANTITIES, band_spectra, level_db, third_octave_bands

BOGIE = np.array([0.0, -2.5])
THREE = np.array([0.0, -1.8, -4.4])


def frf_matrix(params, f, alpha, loads, eta):
    """Per frequency, solve the 3N equations for unit roughness at each wheel in turn.

    Unknowns (U_1..U_N, W_1..W_N, F_1..F_N): wheel ``-M ω² U_j = -F_j``, contact
    ``F_j = k_j (r_j + U_j - W_j)``, rail ``W_j = Σ_k α_jk F_k``. Returns the contact
    force, wheel and rail displacement per unit roughness at wheel k: three (N, N).
    """
    N = len(loads)
    kc = contact_stiffness(params.contact_constant, np.asarray(loads)) * (1 + 1j * eta)
    w2 = (2 * np.pi * f) ** 2
    I, Z = np.eye(N), np.zeros((N, N))
    A = np.block([[-params.wheel_mass * w2 * I, Z, I],
                  [-np.diag(kc), np.diag(kc), I],
                  [Z, I, -alpha]])
    rhs = np.vstack([Z, np.diag(kc), Z])
    X = np.linalg.solve(A, rhs)
    return X[2 * N:], X[:N], X[N:2 * N]


@pytest.mark.parametrize("positions", [BOGIE, THREE])
@pytest.mark.parametrize("damping", ["hysteretic", "causal"])
def test_coupled_frfs_solve_the_wheel_contact_rail_equations(params, positions, damping):
    f = np.geomspace(5, 2000, 40)
    V = 160 / 3.6
    h = bogie_frfs(params, "medium", f, positions, damping, speed_ms=V)
    alpha = bogie_receptance(params, "medium", f, positions, damping).alpha
    eta = params.eta_contact if damping == "hysteretic" else 0.0
    worst = 0.0
    for i, fi in enumerate(f):
        HF, HU, HW = frf_matrix(params, fi, alpha[i], [params.load] * positions.size, eta)
        r = np.exp(2j * np.pi * fi * positions / V)  # wheel j meets the roughness at x_j + V t
        for got, H in ((h.contact_force, HF), (h.wheel_displacement, HU),
                       (h.rail_displacement, HW)):
            ref = H @ r
            worst = max(worst, np.max(np.abs(got[i] / ref - 1)))
    assert worst < 2e-13, f"max relative difference {worst:.2e}"  # measured 4.4e-14


def test_one_wheel_equals_todays_frfs_and_spectra(params):
    f = np.geomspace(5, 2000, 100)
    for damping in ("hysteretic", "causal", "viscous"):
        a, b = bogie_frfs(params, "soft", f, [0.0], damping), track_frfs(params, "soft", f, damping)
        for name in ("contact_force", "wheel_displacement", "rail_displacement"):
            err = np.max(np.abs(getattr(a, name)[:, 0] / getattr(b, name) - 1))
            assert err < 5e-15, f"{damping} {name}: {err:.2e}"  # measured 1.8e-15
    a, b = bogie_band_spectra(params, "stiff", [0.0]), band_spectra(params, "stiff")
    for q in QUANTITIES:
        err = np.max(np.abs(getattr(a, q)[0] / getattr(b, q) - 1))
        assert err < 1e-15, f"{q}: {err:.2e}"  # measured 2.2e-16


@pytest.mark.parametrize("positions,kmh,bands", [
    (BOGIE, 160, (2, 9, 14, 20)),  # 16, 80, 250, 1000 Hz
    (np.array([0.0, -2.0, -5.0]), 60, (17,)),  # 500 Hz: ~35 interference ripples per band
])
def test_band_spectra_against_the_cross_spectral_matrix(params, positions, kmh, bands):
    """G_j = h_j S h_j^H with S_kl = S_r(ω) exp(iω(x_k - x_l)/V): the wheels see one
    roughness, delayed; adaptive quadrature over each band."""
    V = kmh / 3.6
    N = positions.size
    eq = bogie_equilibrium_of(params, "medium", positions)
    s = bogie_band_spectra(params, "medium", positions, equilibrium=eq, speed_ms=V)
    psd = psd_from_spec(params.roughness)
    c, lo, hi = third_octave_bands(10, 1000)

    def G(f, j, which):
        alpha = bogie_receptance(params, "medium", [f], positions, equilibrium=eq).alpha[0]
        H = frf_matrix(params, f, alpha, [params.load] * N, params.eta_contact)[which][j]
        if which:  # displacements -> velocities
            H = H * 2j * np.pi * f
        ph = np.exp(2j * np.pi * f * positions / V)
        S = temporal_psd(psd, 2 * np.pi * f, V) * np.outer(ph, ph.conj())
        return (H @ S @ H.conj()).real * 2 * np.pi

    worst = 0.0
    for i in bands:
        for j in range(N):
            for which, q in ((0, "contact_force_rms"), (1, "wheel_velocity_rms"),
                             (2, "rail_velocity_rms"))[:3 if N == 2 else 1]:
                ref = np.sqrt(quad(G, lo[i], hi[i], args=(j, which), epsabs=0, epsrel=1e-10,
                                   limit=2000)[0])
                worst = max(worst, abs(getattr(s, q)[j, i] / ref - 1))
    assert worst < 3e-14, f"max relative difference {worst:.2e}"  # measured 7.4e-15


def test_far_apart_wheels_each_see_the_single_wheels_spectrum(params):
    s = bogie_band_spectra(params, "medium", [0.0, -60.0], f_hi=160.0)
    one = band_spectra(params, "medium", f_hi=160.0)
    for q in QUANTITIES:
        err = np.max(np.abs(getattr(s, q) / getattr(one, q)[None, :] - 1))
        assert err < 1.5e-14, f"{q}: {err:.2e}"  # measured 3.7e-15
    centre, dl = level_changes(params, "medium", [0.0, -60.0], f_hi=160.0)
    assert np.array_equal(centre, one.band_centre)
    worst = max(np.max(np.abs(v)) for v in dl.values())
    assert worst < 2.5e-13, f"level change of decoupled wheels {worst:.2e} dB"  # 5.7e-14 dB


# --- command line -------------------------------------------------------------------------

def run_json(capsys, *argv):
    code = main(list(argv) + ["--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_cli_equilibrium_wheels(capsys, params):
    doc = run_json(capsys, "equilibrium", "--pad", "medium", "--wheels", "2", "--spacing", "2.5")
    eq = bogie_equilibrium_of(params, "medium", BOGIE)
    assert [w["x"] for w in doc["wheels"]] == [0.0, -2.5]
    assert [w["w0"] for w in doc["wheels"]] == eq.w0.tolist()
    assert doc["segments"] == eq.segments()
    assert doc["segments"][0]["start"] is None and doc["segments"][-1]["end"] is None
    assert set(doc["segments"][0]) >= {"start", "end", "k_pad", "k_ballast"}
    today = run_json(capsys, "equilibrium", "--pad", "medium", "--load", "6e4")
    one = run_json(capsys, "equilibrium", "--pad", "medium", "--load", "6e4", "--wheels", "1")
    for k in ("w0", "l1", "l2", "w12", "w23", "k1", "k2", "k3", "zones", "w_limit"):
        assert one[k] == today[k], k
    assert one["wheels"] == [{"x": 0.0, "w0": today["w0"]}] and len(one["segments"]) == 5
    pos = run_json(capsys, "equilibrium", "--pad", "medium", "--positions", "0,-2.5")
    assert pos["wheels"] == doc["wheels"]


def test_cli_receptance_frf_spectrum_wheels(capsys, params):
    grid = ["--fmin", "10", "--fmax", "700", "--n", "5"]
    doc = run_json(capsys, "receptance", "--pad", "stiff", "--wheels", "2", "--spacing", "2.5",
                   *grid)
    m = np.array(doc["matrix"]["real"]) + 1j * np.array(doc["matrix"]["imag"])
    assert m.shape == (5, 2, 2)
    assert np.array_equal(m, bogie_receptance(params, "stiff", doc["f"], BOGIE).alpha)
    one = run_json(capsys, "receptance", "--pad", "stiff", "--wheels", "1", *grid)
    today = run_json(capsys, "receptance", "--pad", "stiff", *grid)
    assert one["real"] == today["real"] and one["imag"] == today["imag"]
    assert np.array(one["matrix"]["real"]).shape == (5, 1, 1)
    frf = run_json(capsys, "frf", "--pad", "medium", "--wheels", "2", "--spacing", "2.5",
                   "--speed", "120", *grid)
    h = bogie_frfs(params, "medium", frf["f"], BOGIE, speed_kmh=120)
    assert len(frf["contact_force"]) == 2 and frf["speed"] == pytest.approx(120 / 3.6)
    for j in range(2):
        got = np.array(frf["rail_displacement"][j]["real"]) + \
            1j * np.array(frf["rail_displacement"][j]["imag"])
        assert np.array_equal(got, h.rail_displacement[:, j])
    sp = run_json(capsys, "spectrum", "--pad", "medium", "--positions", "0,-2.5")
    s = bogie_band_spectra(params, "medium", BOGIE)
    assert np.array(sp["rail_velocity_rms"]).shape == (2, s.band_centre.size)
    assert sp["contact_force_level"] == level_db(s.contact_force_rms, "contact_force_rms").tolist()
    assert sp["band_nominal"][:3] == [10.0, 12.5, 16.0]


@pytest.mark.parametrize("argv,msg", [
    (["--wheels", "0", "--spacing", "1"], "--wheels must be an integer >= 1, got 0"),
    (["--wheels", "2"], "--wheels 2 needs --spacing S"),
    (["--wheels", "2", "--spacing", "-1"], "--spacing must be finite and > 0"),
    (["--spacing", "2"], "--spacing needs --wheels N"),
    (["--positions", "0,0"], "wheel positions must be distinct"),
    (["--positions", "0,-2", "--wheels", "2"], "either --positions or --wheels/--spacing"),
    (["--positions", "0,a"], "wheel position must be a number"),
    (["--wheels", "2", "--spacing", "0.6", "--load", "2e5"], "applicability limit"),
])
def test_cli_wheel_errors(capsys, argv, msg):
    for cmd in (["equilibrium"], ["spectrum"], ["receptance", "--fmin", "10", "--fmax", "10",
                                                "--n", "1"]):
        code = main(cmd + ["--pad", "soft", "--json"] + argv)
        out, err = capsys.readouterr()
        assert code == 2 and out == ""
        assert err.startswith("railtrack: error: ") and msg in err and err.count("\n") == 1


def test_cli_csv_with_several_wheels_is_an_error(capsys):
    code = main(["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "10", "--n", "1",
                 "--wheels", "2", "--spacing", "2.5", "--csv"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err == ("railtrack: error: --csv is not available with several wheels "
                   "(--wheels/--positions); use --json\n")
