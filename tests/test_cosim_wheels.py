"""Several wheels in the time domain (N-port FMU, N-wheel hermite coupling) against the
coupled frequency domain, the N-wheel step map against the single-wheel one, CLI errors."""
import json
import subprocess
import sys

import numpy as np
import pytest

from railtrack.timedomain import stepmap
from railtrack.frequency.bogie import bogie_frfs
from railtrack.timedomain.cosim import TrackFMU
from railtrack.timedomain.cosim_wheels import simulate_wheels
from railtrack.timedomain.excitation import harmonic_roughness
from railtrack.statespace.fits import load_fit, model_of
from railtrack.fmu.build import build_fmus
from railtrack.track.hertz import contact_stiffness
from railtrack.statespace.mimo import MatrixStateSpace
from railtrack.frequency.multiwheel import wheel_positions

X = wheel_positions(2, 2.5)


@pytest.fixture(scope="module")
def bogie_fmu(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("bogie"), positions=X)["python"]


def test_one_wheel_step_map_is_the_single_wheel_hermite_map(params):
    """The N-port hermite step map with N = 1 against :func:`stepmap.step_map`'s own."""
    ss = model_of(load_fit(params, "medium"))
    one = MatrixStateSpace(np.asarray(ss.A), np.asarray(ss.B).reshape(-1, 1),
                           np.asarray(ss.C).reshape(1, -1))
    k = float(contact_stiffness(params.contact_constant, params.load))
    for h in (1e-4, 1e-3):
        rho1 = stepmap.spectral_radius(ss, params.wheel_mass, k, h, "hermite")
        rhoN = stepmap.bogie_spectral_radius(one, params.wheel_mass, k, h)
        e1 = stepmap.step_error(ss, params.wheel_mass, k, h, "hermite", [50.0, 700.0])
        eN = stepmap.bogie_step_error(one, params.wheel_mass, k, h, [50.0, 700.0], [0.0], 30.0)
        assert rhoN == pytest.approx(rho1, rel=1e-12, abs=0)
        np.testing.assert_allclose(eN, e1, rtol=1e-5, atol=0,
                                   err_msg=f"h {h}: {eN} vs {e1}")


@pytest.mark.parametrize("f", [150.0, 600.0])
def test_harmonic_roughness_per_wheel_force_matches_coupled_frequency_domain(
        bogie_fmu, params, f):
    """Steady per-wheel force amplitude and phase at h = 1e-4 s against the coupled 2x2
    solve with the exact (unfitted) causal receptance matrix."""
    track = TrackFMU(bogie_fmu)
    try:
        run = simulate_wheels(track, params, harmonic_roughness(1e-6, f), 0.35, 1e-4,
                              params.speed)
    finally:
        track.close()
    t = run.time
    keep = t >= 0.2
    w = 2 * np.pi * f
    basis = np.column_stack([np.cos(w * t[keep]), np.sin(w * t[keep]), np.ones(keep.sum())])
    c = np.linalg.lstsq(basis, run.contact_force[keep], rcond=None)[0]
    # r = a sin(ωt) = Re(-i a e^{iωt}): the force phasor per metre is (c0 - i c1) / (-i a)
    got = (c[0] - 1j * c[1]) / (-1j * 1e-6)
    ref = bogie_frfs(params, "medium", [f], X, "causal", speed_ms=params.speed).contact_force[0]
    err = np.abs(got / ref - 1)
    assert np.all(err <= 0.005), f"{f} Hz: per-wheel relative error {err}"
    print(f"{f} Hz: per-wheel force phasor error {err}")
    assert not run.meta["contact_lost"]


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "railtrack.cli", *args], capture_output=True,
                          text=True)


@pytest.mark.parametrize("extra, message", [
    (["--scheme", "midpoint"], "--scheme midpoint: several wheels are coupled with --scheme "
                               "hermite only"),
    (["--in-process"], "--in-process is not available with several wheels"),
    (["--fmu", "native3"], "--fmu must name a .fmu file, got native3"),
])
def test_simulate_wheels_errors(tmp_path, extra, message):
    out = tmp_path / "run.csv"
    res = _cli("simulate", "--pad", "medium", "--wheels", "2", "--spacing", "2.5",
               "--roughness", "harmonic", "--frequency", "100", "--duration", "0.01",
               "--step", "1e-4", "--out", str(out), *extra)
    assert res.returncode == 2 and f"railtrack: error: {message}" in res.stderr, res.stderr
    assert "Traceback" not in res.stderr and not out.exists()


def test_simulate_wheels_csv_columns(tmp_path, bogie_fmu):
    out = tmp_path / "run.csv"
    res = _cli("simulate", "--pad", "medium", "--wheels", "2", "--spacing", "2.5",
               "--roughness", "harmonic", "--frequency", "100", "--duration", "0.005",
               "--step", "1e-4", "--out", str(out), "--fmu", str(bogie_fmu), "--json")
    assert res.returncode == 0, res.stderr
    head = out.read_text().splitlines()[0].split(",")
    for name in ("contact_force", "wheel_displacement", "rail_displacement", "roughness",
                 "contact_lost"):
        assert f"{name}_1" in head and f"{name}_2" in head
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    r1, r2 = data[:, head.index("roughness_1")], data[:, head.index("roughness_2")]
    speed = json.loads(out.with_suffix(".json").read_text())["speed"]
    t = data[:, 0]
    # wheel 2, 2.5 m behind, meets the roughness wheel 1 met 2.5/V earlier
    np.testing.assert_allclose(r2, 1e-6 * np.sin(2 * np.pi * 100 * (t - 2.5 / speed)),
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(r1, 1e-6 * np.sin(2 * np.pi * 100 * t), rtol=0, atol=1e-15)


def test_one_wheel_keeps_the_single_wheel_run(tmp_path):
    """``--wheels 1`` is today's ``simulate``: the same CSV, byte for byte."""
    outs = []
    for extra in ([], ["--wheels", "1"]):
        out = tmp_path / f"run{len(outs)}.csv"
        res = _cli("simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency",
                   "100", "--duration", "0.01", "--step", "1e-4", "--out", str(out),
                   "--in-process", *extra)
        assert res.returncode == 0, res.stderr
        outs.append(out.read_text())
    assert outs[0] == outs[1] and outs[0].startswith("time,contact_force,")


def test_random_roughness_per_wheel_bands_match_coupled_frequency_domain(tmp_path, params):
    """compare --wheels 2: per-wheel 1/3-octave band rms of contact force, wheel and rail
    velocity (native multi-port FMU, h = 1e-4 s, one 1 s window) against the coupled 2x2
    frequency domain with causal damping, 31.5-630 Hz (measured: 0.26 dB at most)."""
    fmus = build_fmus(tmp_path, positions=X, kinds=("native",))
    res = _cli("compare", "--pad", "medium", "--wheels", "2", "--spacing", "2.5", "--window",
               "1", "--settle", "0.3", "--fmu", str(fmus["native"]), "--json")
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    diff = np.array([doc["difference_db"][q] for q in ("contact_force_rms",
                                                       "wheel_velocity_rms",
                                                       "rail_velocity_rms")])
    assert diff.shape == (3, 2, len(doc["band_centre"]))
    worst = float(np.abs(diff).max())
    assert worst <= 0.5, f"per-wheel band difference up to {worst:.3f} dB"
    assert doc["max_abs_difference_db_31_5_630"] == pytest.approx(worst, rel=1e-12, abs=0)


@pytest.mark.parametrize("f_top, f_low, tolerance", [(350.0, None, 0.02), (1000.0, 20.0, 0.01)])
def test_step_choice_is_the_largest_stable_step_within_the_tolerance(params, f_top, f_low,
                                                                     tolerance):
    """:func:`stepmap.bogie_largest_step` (the error first, the eigenvalues of the one step
    that holds the tolerance) against every R10 step tried in turn: below Nyquist, spectral
    radius < 1 (eigenvalues taken here), error within the tolerance. At 350 Hz and 2 % the
    step 1.25e-3 s holds the tolerance (1.1 %) but is unstable (spectral radius 1.15, between
    two stable steps): 1e-3 s is the answer."""
    from railtrack.timedomain.cosim_wheels import _fit_model
    ss = _fit_model(params, X)
    M, k = params.wheel_mass, float(contact_stiffness(params.contact_constant, params.load))
    freqs = np.array([f_top]) if f_low is None else np.geomspace(f_low, f_top, 12)
    want = next(float(h) for h in stepmap.R10_STEPS[::-1] if f_top < 0.5 / h
                and np.abs(np.linalg.eigvals(stepmap.bogie_step_map(ss, M, k, h)[0])).max() < 1
                and stepmap.bogie_step_error(ss, M, k, h, freqs, X, 44.4).max() <= tolerance)
    stepmap._MAPS.clear()
    assert stepmap.bogie_largest_step(ss, M, k, f_top, X, 44.4, tolerance, f_low) == want
    if f_low is None:
        assert want == 1e-3
