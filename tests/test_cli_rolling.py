"""``build-fmu / simulate / compare --support discrete`` on a copy of the parameter set whose
bay fit is the closed-form test family's (tests/bayref.py): what the commands write, the
sleeper-passing line in a smooth-rail run, one-line refusals; ``compare``'s roughness part
on a track without sleepers against the frequency domain (sum over the roughness harmonics
of |H(f) a|²/2, H from the frozen receptance: another method than the time stepping)."""
import json
import shutil

import numpy as np
import pytest

import bayref
from railtrack.cli import main
from railtrack.frequency.interaction import wheel_rail_frfs
from railtrack.frequency.roughness import psd_from_spec
from railtrack.frequency.spectra import third_octave_bands
from railtrack.statespace.bayfiles import bay_fit_document, write_bay_fits
from railtrack.statespace.bayfits import BayFits, fit_bay
from railtrack.timedomain.excitation import random_roughness
from railtrack.track.hertz import contact_stiffness
from railtrack.track.parameters import load_parameters
from railtrack.resources import MODELS_DIR


@pytest.fixture(scope="module")
def fits():
    return fit_bay(bayref.family(), n_samples=250)[0]


@pytest.fixture(scope="module")
def param_set(fits, tmp_path_factory):
    root = tmp_path_factory.mktemp("params")
    for name in ("uic60_cfr.toml", "causal.json", "fits", "load_fits"):
        src = MODELS_DIR / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, root / name)
    path = root / "uic60_cfr.toml"
    p = load_parameters(path)
    write_bay_fits(p, bay_fit_document(p, "medium", "euler-bernoulli", fits,
                                       {"fit_band": [1.0, 5000.0]}))
    out = tmp_path_factory.mktemp("bayfmus")
    assert main(["build-fmu", "--support", "discrete", "--params", str(path), "--out",
                 str(out), "--json"]) == 0
    return path, out


def test_build_fmu_writes_the_three_bay_fmus(param_set, capsys):
    path, out = param_set
    assert sorted(p.name for p in out.glob("*.fmu")) == [
        "RailTrackBay.fmu", "RailTrackBayNative.fmu", "RailTrackBayNative3.fmu"]


def test_simulate_on_a_smooth_rail_shows_the_passing_line(param_set, tmp_path, capsys, fits):
    path, out = param_set
    csv = tmp_path / "smooth.csv"
    assert main(["simulate", "--pad", "medium", "--support", "discrete", "--roughness", "none",
                 "--speed", "160", "--duration", "0.4", "--fmu",
                 str(out / "RailTrackBayNative.fmu"), "--params", str(path), "--out", str(csv),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    V = 160 / 3.6
    assert abs(summary["passing_frequency"] - V / bayref.BAY) < 1e-9
    meta = json.loads(csv.with_suffix(".json").read_text())
    assert meta["support"] == "discrete" and meta["roughness"] == "none"
    d = np.loadtxt(csv, delimiter=",", skiprows=1)
    h = summary["step"]
    m = int(round(20 * bayref.BAY / V / h))  # 20 bays
    F = d[-m:, 1]
    X = np.abs(np.fft.rfft(F - F.mean())) * 2 / m
    f = np.fft.rfftfreq(m, h)
    line = X[np.argmin(abs(f - V / bayref.BAY))]
    assert line > 100 and line > 20 * np.median(X)  # a line, not noise: 2.3 kN here


@pytest.mark.parametrize("argv,needle", [
    (["--beam", "timoshenko"], "--beam timoshenko needs --support discrete"),
    (["--roughness", "none"], "--roughness none (a smooth rail) needs --support discrete"),
    (["--support", "discrete", "--load", "90000"], "made at the parameter set's load"),
    (["--support", "discrete", "--in-process"], "--in-process is not available"),
])
def test_refusals_are_one_line(param_set, tmp_path, capsys, argv, needle):
    path, out = param_set
    base = ["simulate", "--pad", "medium", "--duration", "0.01", "--params", str(path),
            "--out", str(tmp_path / "x.csv")]
    if "--roughness" not in argv:
        base += ["--roughness", "none"]
    assert main(base + argv) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1, err


def test_a_continuous_fmu_is_refused_for_a_rolling_run(param_set, tmp_path, capsys):
    path, out = param_set
    fake = tmp_path / "RailTrackNative.fmu"
    shutil.copy(out / "RailTrackBayNative.fmu", tmp_path / "bay.fmu")
    fake.write_bytes(b"not an fmu")
    assert main(["simulate", "--pad", "medium", "--support", "discrete", "--roughness", "none",
                 "--duration", "0.01", "--fmu", str(fake), "--params", str(path), "--out",
                 str(tmp_path / "y.csv")]) == 2
    assert "not a discrete-support FMU" in capsys.readouterr().err


def test_compare_without_sleepers_is_the_frequency_domain(param_set, tmp_path, fits):
    """A bay fit without variation along the bay (every knot the mid-span one): no
    parametric part, and the roughness part per band is the linear frequency-domain
    response to the same roughness harmonics."""
    from railtrack.timedomain.rolling_compare import compare_rolling
    path, _ = param_set
    p = load_parameters(path)
    j = fits.n_knots - 1
    flat = BayFits(fits.bay, fits.A, fits.B, np.tile(fits.C[j], (fits.n_knots, 1)),
                   np.full(fits.n_knots, fits.w0[j]), fits.u, fits.pinned_pinned_frequency)
    from railtrack.fmu.bay import build_bay_native, quasi_static_table
    from railtrack.resources import FMU_SRC
    doc = {**flat.to_dict(), "pad": "medium", "beam": "euler-bernoulli", "static_load": p.load,
           "check": {"fit_band": [1.0, 5000.0]}, "moving_static_load": quasi_static_table()}
    fmu = build_bay_native(tmp_path, [doc], FMU_SRC, "2.0")
    V, seed = 160 / 3.6, 3
    window = 20 * flat.bay / V  # compare_rolling rounds the window to whole bays
    rough = random_roughness(psd_from_spec(p.roughness), V, window, 20.0, 2500.0, seed)
    k_H = float(contact_stiffness(p.contact_constant, p.load))
    H = wheel_rail_frfs(rough.f, flat.receptance(rough.f, 0.0)[0], p.wheel_mass, k_H)
    centre, lower, upper = third_octave_bands(31.5, 2500.0)
    inside = [(rough.f >= lo) & (rough.f < hi) for lo, hi in zip(lower, upper)]
    fd = np.array([np.sqrt(np.sum(np.abs(H.contact_force[b] * rough.amplitude[b]) ** 2) / 2)
                   for b in inside])
    res = compare_rolling(p, flat, fmu, speed=V, window=0.27, settle=0.15, step=1e-4,
                          seed=seed, reference={"contact_force_rms": fd})
    assert res["window_bays"] == 20 and res["window"] == window
    assert max(res["parametric"]["contact_force_rms"]) < 1e-6  # N: nothing but round-off
    diff = np.array(res["roughness_part_difference_db"]["contact_force_rms"])
    assert np.abs(diff).max() < 0.2, diff  # measured 0.05 dB (Hertz nonlinearity)
    assert np.allclose(res["roughness_part"]["contact_force_rms"],
                       res["time_domain"]["contact_force_rms"], rtol=1e-12, atol=0)
