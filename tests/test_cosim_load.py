"""``simulate`` and ``compare`` at another static wheel load (``--load``): the FMU's
static_load, the wheel's weight and equilibrium, the frequency domain at the same load."""
import json
import math

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.timedomain.cosim import InProcessTrack, TrackFMU, ensure_fmu, simulate
from railtrack.timedomain.excitation import Defect, harmonic_roughness
from railtrack.fmu.build import build_fmu
from railtrack.statespace.loadfits import read_load_fits

LOAD = 50e3


@pytest.fixture(scope="module")
def fmu(tmp_path_factory, params):
    return ensure_fmu(params, build_fmu(tmp_path_factory.mktemp("fmu")))


def band_agreement(tmp_path, capsys, fmu_spec, load):
    """``compare --load`` against ``spectrum --load --damping causal``: largest band
    difference (dB) per quantity, and the compare document."""
    assert main(["spectrum", "--pad", "medium", "--damping", "causal", "--speed", "160",
                 "--load", repr(load), "--json"]) == 0
    fd = json.loads(capsys.readouterr().out)
    assert main(["compare", "--pad", "medium", "--speed", "160", "--window", "4.0",
                 "--settle", "0.5", "--step", "1e-4", "--load", repr(load), "--fmu",
                 str(fmu_spec), "--out", str(tmp_path / "cmp"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    centre, got = np.array(fd["band_centre"]), np.array(doc["band_centre"])
    assert np.all(np.isin(np.round(got, 6), np.round(centre, 6)))
    worst = {}
    for q in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        ref = np.interp(got, centre, fd[q])
        worst[q] = float(np.abs(20 * np.log10(np.array(doc["time_domain"][q]) / ref)).max())
        # the comparison's own frequency domain is the spectrum at that load
        own = np.array(doc["frequency_domain_causal"][q])
        assert np.allclose(own, ref, rtol=1e-9, atol=0), (q, np.max(np.abs(own / ref - 1)))
    return worst, doc


def test_compare_at_50_kN_matches_the_spectrum_at_50_kN(tmp_path, capsys, fmu):
    """The same tolerance as at 100 kN (tests/test_cosim.py: 0.42 dB); measured 0.081 dB."""
    worst, doc = band_agreement(tmp_path, capsys, fmu, LOAD)
    assert doc["load"] == LOAD
    assert max(worst.values()) <= 0.42, f"largest band difference, dB: {worst}"


def test_compare_and_spectrum_differ_between_loads(tmp_path, capsys, fmu):
    """The load matters: the 50 kN run against the 100 kN spectrum is far outside the
    tolerance (so the agreement above is not the 100 kN model's)."""
    assert main(["spectrum", "--pad", "medium", "--damping", "causal", "--speed", "160",
                 "--json"]) == 0
    fd100 = json.loads(capsys.readouterr().out)
    assert main(["spectrum", "--pad", "medium", "--damping", "causal", "--speed", "160",
                 "--load", repr(LOAD), "--json"]) == 0
    fd50 = json.loads(capsys.readouterr().out)
    q = "contact_force_rms"
    diff = np.abs(20 * np.log10(np.array(fd50[q]) / np.array(fd100[q]))).max()
    assert diff > 2.0, diff


def test_compare_at_50_kN_through_the_native_fmu(tmp_path, capsys, params):
    """As above through the native FMU (FMI 2.0, C)."""
    from railtrack.fmu.build import build_fmus
    path = build_fmus(tmp_path / "native", params.source, kinds=("native",))["native"]
    worst, _ = band_agreement(tmp_path, capsys, path, LOAD)
    assert max(worst.values()) <= 0.42, f"largest band difference, dB: {worst}"


def hertz_approach(params, load):
    """Static contact approach (m) of the Hertz law F = C_c δ^(3/2), computed here."""
    return (load / params.contact_constant) ** (2.0 / 3.0)


def test_simulate_starts_in_equilibrium_at_the_load(tmp_path, capsys, params, fmu):
    """Rows at t = 0: the force is the load, the rail at 'equilibrium --load' w0 (0.1 %),
    the wheel centre the Hertz approach below it; the sidecar records the load."""
    assert main(["equilibrium", "--pad", "soft", "--load", "30000", "--json"]) == 0
    w0 = json.loads(capsys.readouterr().out)["w0"]
    out = tmp_path / "s.csv"
    assert main(["simulate", "--pad", "soft", "--roughness", "harmonic", "--frequency", "60",
                 "--amplitude", "1e-7", "--duration", "0.02", "--step", "1e-4", "--load",
                 "30000", "--fmu", str(fmu), "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    data = np.genfromtxt(out, delimiter=",", names=True)
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["load"] == 30e3 and meta["static_load"] == 30e3
    assert data["contact_force"][0] == pytest.approx(30e3, rel=1e-12, abs=0)
    # measured 3.5e-13 (linear foundation at 30 kN: exact; the CSV has 12 digits)
    assert abs(data["rail_displacement"][0] / w0 - 1) <= 2e-12
    approach = data["wheel_displacement"][0] - data["rail_displacement"][0]
    assert approach == pytest.approx(hertz_approach(params, 30e3), rel=7e-11, abs=0)  # 1.4e-11
    # the mean force over the run is the load (the wheel's weight), not 100 kN
    assert abs(data["contact_force"].mean() / 30e3 - 1) < 0.01


def test_fmu_and_in_process_track_agree_at_a_light_load_with_contact_loss(params, fmu):
    """At 20 kN a 0.4 mm flat lifts the wheel: contact is lost and regained through the FMU
    as today; the same run on the in-process blend agrees to rounding (2e-15 of the peak)."""
    load = 20e3
    flat = Defect("flat", 4e-4, 0.06, params.speed, 0.01, 0.46)
    runs = []
    for track in (TrackFMU(fmu, "medium", static_load=load),
                  InProcessTrack(params, "medium", load)):
        try:
            runs.append(simulate(track, params, flat, 0.06, 2e-5, load=load))
        finally:
            track.close()
    a, b = runs
    assert a.meta["contact_lost"] and a.contact_lost.any() and a.meta["static_load"] == load
    assert a.contact_force.min() == 0.0 and np.all(np.isfinite(a.contact_force))
    assert a.contact_force[-1] > 0  # regained
    peak = np.abs(a.contact_force).max()
    e = np.abs(a.contact_force - b.contact_force).max() / peak
    assert e <= 1e-14, e  # measured 2.2e-15


def test_explicit_parameter_set_load_is_todays_run(params):
    """``load`` = the parameter set's load gives the default run exactly."""
    r = harmonic_roughness(1e-6, 120.0)
    a = simulate(InProcessTrack(params, "stiff"), params, r, 0.02, 1e-4)
    b = simulate(InProcessTrack(params, "stiff", params.load), params, r, 0.02, 1e-4,
                 load=params.load)
    assert np.array_equal(a.contact_force, b.contact_force)
    assert np.array_equal(a.rail_displacement, b.rail_displacement)


def test_a_track_at_another_load_than_the_wheels_is_refused(params):
    track = InProcessTrack(params, "medium", LOAD)
    with pytest.raises(Exception, match="linearised about 50000.0 N but the wheel load is "
                                        "100000.0 N"):
        simulate(track, params, harmonic_roughness(1e-6, 100.0), 0.01, 1e-4)


@pytest.mark.parametrize("command", ["simulate", "compare"])
@pytest.mark.parametrize("load", ["10000", "150000", "nan"])
def test_load_outside_the_range_is_refused_before_anything_is_built(
        tmp_path, capsys, monkeypatch, params, command, load):
    import railtrack.timedomain.cosim
    import railtrack.fmu.build

    def built(*a, **k):
        raise AssertionError("an FMU was built before the refusal")
    monkeypatch.setattr(railtrack.fmu.build, "build_fmu", built)
    monkeypatch.setattr(railtrack.timedomain.cosim, "build_fmu", built)
    out = tmp_path / ("s.csv" if command == "simulate" else "cmpdir")
    args = ([command, "--pad", "medium", "--load", load, "--out", str(out)]
            + (["--roughness", "harmonic", "--frequency", "100", "--duration", "0.01"]
               if command == "simulate" else []))
    assert main(args) == 2
    o, err = capsys.readouterr()
    assert o == "" and err.startswith("railtrack: error: ") and len(err.splitlines()) == 1
    hi = read_load_fits(params, "medium")["load_max"]
    if load == "nan":
        assert "--load must be finite" in err, err
    else:
        assert (f"--load {float(load):.6g} N is outside the loads served with pad 'medium': "
                f"allowed 20000 to {hi:.6g} N") in err, err
    assert not out.exists()


@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_several_wheels_at_another_load_are_refused(tmp_path, capsys, command):
    args = ([command, "--pad", "medium", "--load", "50000", "--wheels", "2", "--spacing",
             "2.5", "--out", str(tmp_path / ("s.csv" if command == "simulate" else "c"))]
            + (["--roughness", "harmonic", "--frequency", "100", "--duration", "0.01"]
               if command == "simulate" else []))
    assert main(args) == 2
    o, err = capsys.readouterr()
    assert o == "" and err.startswith("railtrack: error: ")
    assert ("--load 50000 N with several wheels: the multi-port FMU serves the parameter "
            "set's load only (100000 N)") in err, err


def test_a_multi_port_fmu_outside_its_range_is_refused_with_it(params, tmp_path):
    """A multi-port FMU built from the bogie's load grid serves 50 kN (issue 23) and refuses
    a load beyond its range, naming it."""
    from railtrack.errors import RailtrackError
    from railtrack.statespace.bogieloadfits import read_bogie_load_fits
    hi = read_bogie_load_fits(params, [0.0, -2.5])["load_max"]
    path = build_fmu(tmp_path, params.source, positions=[0.0, -2.5])
    with pytest.raises(RailtrackError, match=rf"serves static_load 20000 to {hi:.6g} N, not "
                                             rf"200000 N \(every wheel at it\)"):
        TrackFMU(path, "medium", static_load=2e5)
    track = TrackFMU(path, "medium", static_load=LOAD)
    assert track.static_load == LOAD
    track.close()


def test_a_default_fmu_built_before_the_load_range_is_rebuilt(tmp_path, monkeypatch, params):
    """fmu_build/RailTrack.fmu of the same parameters but from before the load grids
    (static_load without min < max) is rebuilt, so that --load works."""
    import re
    import zipfile
    import railtrack.timedomain.cosim
    path = build_fmu(tmp_path, params.source)
    old = tmp_path / "old.fmu"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(old, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb' (min|max)="[^"]*"', b"", data)
            dst.writestr(item, data)
    old.replace(path)
    monkeypatch.setattr(railtrack.timedomain.cosim, "DEFAULT_OUT", tmp_path)
    assert not railtrack.timedomain.cosim._serves_load_range(path)
    assert ensure_fmu(params) == path
    assert railtrack.timedomain.cosim._serves_load_range(path)
    track = TrackFMU(path, "medium", static_load=LOAD)
    try:
        assert track.static_load == LOAD
    finally:
        track.close()


@pytest.mark.parametrize("end, offset", [("load_max", 1e-4), ("load_min", -1e-7)])
def test_load_just_beyond_an_end_is_shown_as_given(capsys, params, end, offset):
    """A load a hair beyond an end must not be printed as the end itself ('--load 142500 N
    is outside ... allowed 20000 to 142500 N' contradicted itself)."""
    doc = read_load_fits(params, "medium")
    load = doc[end] + offset
    out = "/nonexistent-dir-review/s.csv"
    assert main(["simulate", "--pad", "medium", "--load", repr(load), "--out", out,
                 "--roughness", "harmonic", "--frequency", "100", "--duration", "0.01"]) == 2
    o, err = capsys.readouterr()
    assert o == "" and len(err.splitlines()) == 1, err
    assert err.startswith(f"railtrack: error: --load {load!r} N is outside the loads served "
                          f"with pad 'medium': allowed {doc['load_min']:.6g} to "
                          f"{doc['load_max']:.6g} N"), err
