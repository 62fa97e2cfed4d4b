"""Load profiles in the co-simulation harness and the load-following model through the
default (hermite) coupling (issue 23 items 2-4): the 100 -> 30 kN ramp with both one-wheel
FMU kinds against the static curve of ``railtrack equilibrium --load`` along it; the free
mass under the profile against a numerical double integral; CSV errors.

Second methods: the equilibrium of the nonlinear beam (``railtrack equilibrium --load``,
the CLI), the trapezoidal double integral of the profile written here.
"""
import json

import numpy as np
import pytest

from railtrack.cli import main as cli_main
from railtrack.errors import ParameterError
from railtrack.fmu.build import build_fmus
from railtrack.timedomain.cosim import TrackFMU
from railtrack.timedomain.excitation import harmonic_roughness
from railtrack.timedomain.loadprofile import (load_profile, read_load_profile,
                                              simulate_with_profile, wheel_load_motion)

RAMP = ([0.0, 1.0, 9.0, 10.0], [100e3, 100e3, 30e3, 30e3])


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("profile"), kinds=("python", "native"))


def test_free_mass_under_the_profile_is_the_double_integral():
    prof = load_profile([0.0, 0.3, 1.0, 1.2], [50e3, 80e3, 40e3, 45e3])
    M = 600.0
    t = np.linspace(0.0, 1.5, 150001)
    a = (prof.at(t) - 50e3) / M
    v = np.concatenate([[0.0], np.cumsum((a[1:] + a[:-1]) / 2 * np.diff(t))])
    u = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2 * np.diff(t))])
    got_u, got_v = wheel_load_motion(prof, M, t)
    # measured 3e-13 and 2e-11 (the reference's quadrature)
    assert np.max(np.abs(got_v - v)) <= 1e-12 * np.max(np.abs(v))
    assert np.max(np.abs(got_u - u)) <= 1e-10 * np.max(np.abs(u))


@pytest.mark.parametrize("text,needle", [
    ("t,load\n0,1e5\n", "the header must be time,load"),
    ("time,load\n0,1e5\n1,abc\n", "every value must be a number"),
    ("time,load\n0.5,1e5\n1,9e4\n", "time must start at 0 s"),
    ("time,load\n0,1e5\n0,9e4\n", "increase strictly"),
    ("time,load\n0,1e5\n1,-2\n", "loads must be > 0 N"),
])
def test_bad_profiles_are_refused_naming_the_problem(tmp_path, text, needle):
    path = tmp_path / "p.csv"
    path.write_text(text)
    with pytest.raises(ParameterError, match=needle):
        read_load_profile(path)


def cli_w0(F, capsys):
    capsys.readouterr()  # what the run printed before
    assert cli_main(["equilibrium", "--pad", "medium", "--load", repr(float(F)), "--json"]) == 0
    return json.loads(capsys.readouterr().out)["w0"]


@pytest.mark.parametrize("kind", ["python", "native"])
def test_ramp_through_the_hermite_coupling_follows_the_static_curve(params, fmus, kind,
                                                                     capsys):
    """The issue's ramp, 100 -> 30 kN over 8 s, as the wheel's static load, through the
    default coupling with load_filter_frequency = 2 Hz: the rail displacement within 1 % of
    ``equilibrium --load Q(t)`` at 20 instants; with the switch off it is far off at 30 kN
    (the model stays linearised about 100 kN)."""
    prof = load_profile(*RAMP)
    rough = harmonic_roughness(1e-12, 100.0)  # a smooth rail (1 pm): the load alone
    h = 2e-4  # 1e-3 s: 1.6 % off at 39 kN (the coupling's sensitivities are the 100 kN ones)
    runs = {}
    for f_c in ((2.0, 0.0) if kind == "native" else (2.0,)):
        track = TrackFMU(fmus[kind], "medium", static_load=100e3, load_filter_frequency=f_c)
        try:
            runs[f_c] = simulate_with_profile(track, params, rough, prof, 10.0, h,
                                              output_interval=0.1)
        finally:
            track.close()
    run = runs[2.0]
    worst = 0.0
    for k in range(5, run.time.size, 5):
        ref = cli_w0(run.wheel_load[k], capsys)
        worst = max(worst, abs(run.rail_displacement[k] / ref - 1))
    print(f"{kind}: ramp through hermite: worst {worst:.2%} (measured 0.50 %, near the zone "
          "transition at 33.9 kN)")
    assert worst <= 0.01
    if 0.0 in runs:  # the switch off: linearised about 100 kN throughout
        off = abs(runs[0.0].rail_displacement[-1] / cli_w0(30e3, capsys) - 1)
        print(f"fixed-load model at 30 kN: {off:.1%} off")
        assert off >= 0.05
    # the contact carries the wheel's load quasi-statically
    assert abs(run.contact_force[-1] / 30e3 - 1) <= 1e-7  # measured 9.2e-9


def test_simulate_cli_with_a_profile_and_the_filter(tmp_path, capsys):
    """``simulate --load-profile --load-filter-frequency``: the wheel_load column, the
    sidecar's keys, and the run ending in equilibrium under the profile's last load
    (``equilibrium --load``) within 0.2 %; bad combinations refused naming the option."""
    prof = tmp_path / "p.csv"
    prof.write_text("time,load\n0,100000\n0.05,100000\n0.25,80000\n0.4,80000\n")
    out = tmp_path / "run.csv"
    args = ["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
            "--amplitude", "1e-9", "--duration", "0.4", "--step", "2e-4", "--out", str(out),
            "--load-profile", str(prof), "--load-filter-frequency", "2", "--fmu", "native",
            "--output-interval", "0.01"]
    assert cli_main(args) == 0
    table = np.genfromtxt(out, delimiter=",", names=True)
    side = json.loads(out.with_suffix(".json").read_text())
    assert side["load_filter_frequency"] == 2.0 and side["load_profile"]["load_max"] == 1e5
    assert table["wheel_load"][0] == 1e5 and table["wheel_load"][-1] == 8e4
    ref = cli_w0(8e4, capsys)
    assert abs(table["rail_displacement"][-1] / ref - 1) <= 2e-3  # measured 7.2e-4
    for extra, needle in ((["--load", "5e4"], "--load with --load-profile"),
                          (["--load-filter-frequency", "25"], "--load-filter-frequency must be")):
        capsys.readouterr()
        assert cli_main(args + extra) == 2
        assert needle in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["python", "native"])
def test_the_load_filter_ends_on_the_static_curve_at_host_step_sizes(tmp_path, capsys, kind):
    """100 -> 60 kN over 1 s (2 Hz filter, hermite coupling), 1.3 s held, at the step sizes
    hosts use: the rail ends on ``equilibrium --load 60e3`` within 2e-7 at 1 and 2 ms.
    The coupling's free response holds the start force, so its step sensitivities (found
    about the start load) carry only the change within a step: holding the start load
    instead, the load-following track (linear about its filtered load, not about the start
    load) settled into a false steady state 4.4e-4 off at 1 ms."""
    prof = tmp_path / "p.csv"
    prof.write_text("time,load\n0,100000\n0.2,100000\n1.2,60000\n")
    ref = cli_w0(6e4, capsys)
    off = {}
    for h in ("1e-3", "2e-3"):
        out = tmp_path / f"run_{h}.csv"
        assert cli_main(["simulate", "--pad", "medium", "--roughness", "harmonic",
                         "--frequency", "100", "--amplitude", "1e-12", "--duration", "2.5",
                         "--step", h, "--out", str(out), "--load-profile", str(prof),
                         "--load-filter-frequency", "2", "--fmu", kind,
                         "--output-interval", "0.01"]) == 0
        table = np.genfromtxt(out, delimiter=",", names=True)
        off[h] = abs(table["rail_displacement"][-1] / ref - 1)
    print(f"{kind}: load filter 2 Hz, rail level off the static curve {off['1e-3']:.1e} at "
          f"1 ms, {off['2e-3']:.1e} at 2 ms")
    assert max(off.values()) <= 2e-7  # measured 3.6e-8 (4.4e-4 at 1 ms before the fix)


def test_compare_with_the_load_filter_matches_the_spectrum_at_the_load(tmp_path, capsys, fmus):
    """``compare --load 50e3 --load-filter-frequency 2``: the load-following model under
    random roughness, every band within the fixed-load model's tolerance (0.42 dB,
    tests/test_cosim.py) of ``spectrum --load 50e3 --damping causal`` (the filter passes
    0.2 % of the force at the 44 Hz resonance; the rest sees the receptance at 50 kN)."""
    assert cli_main(["spectrum", "--pad", "medium", "--damping", "causal", "--speed", "160",
                     "--load", "50000", "--json"]) == 0
    fd = json.loads(capsys.readouterr().out)
    assert cli_main(["compare", "--pad", "medium", "--speed", "160", "--window", "2.0",
                     "--settle", "0.5", "--step", "1e-4", "--load", "50000",
                     "--load-filter-frequency", "2", "--fmu", str(fmus["native"]),
                     "--out", str(tmp_path / "cmp"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    centre, got = np.array(fd["band_centre"]), np.array(doc["band_centre"])
    worst = 0.0
    for q in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        ref = np.interp(got, centre, fd[q])
        worst = max(worst, float(np.abs(20 * np.log10(np.array(doc["time_domain"][q])
                                                       / ref)).max()))
    print(f"compare with the load filter at 50 kN: worst band {worst:.3f} dB")
    assert worst <= 0.42


CURVE = ([0.0, 0.3, 2.3, 3.0], [60e3, 60e3, 40e3, 40e3])  # a load drop within the window


def cli_json(argv, capsys):
    capsys.readouterr()
    assert cli_main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


def smoothed(x, h, T=0.1):
    """Two centred moving averages over ``T`` s (triangular, no lag): the roughness'
    response (>= 20 Hz) to 1 % (sinc^2 at 3/T), a quasi-static kink smoothed over T/2."""
    k = int(round(T / h))
    box = np.ones(k) / k
    return np.convolve(np.convolve(x, box, "same"), box, "same")


def rail_level_error(run, instants, capsys):
    """Largest ``|mean w / w0(mean F) - 1|`` at ``instants`` (s): the test's own smoothing,
    ``railtrack equilibrium --load`` at the smoothed contact force."""
    h = run.time[1] - run.time[0]
    w, F = smoothed(run.rail_displacement, h), smoothed(run.contact_force, h)
    k = np.searchsorted(run.time, instants)
    return max(abs(w[i] / cli_w0(F[i], capsys) - 1) for i in k)


def test_compare_with_a_load_profile(params, fmus, capsys):
    """``compare --load-profile``: a load drop 60 -> 40 kN under random roughness with the
    load-following model. The profile's time-weighted mean over the analysed window against
    quadrature here; the bands against the quasi-stationary spectrum, the band power of
    ``spectrum --load Q --damping causal`` averaged over the window's loads (Gauss-Legendre
    in time, here), and the frequency domain at the mean as the output gives it (a
    small-variation approximation: measured below); the rail level against ``equilibrium
    --load`` at the quasi-static load (smoothed here by moving averages). The fixed-load
    model stays linearised at 60 kN: the reported ``static_curve`` measures how far that is
    off as the test's own estimate does."""
    from railtrack.timedomain.compare import compare_random
    prof = load_profile(*CURVE)
    window, settle = 2.0, 0.5
    t = np.linspace(settle, settle + window, 200001)
    mean = float(np.trapezoid(np.interp(t, *CURVE), t) / window)
    runs = {f_c: compare_random(params, "medium", window=window, settle=settle, step=1e-4,
                                fmu_path=str(fmus["native"]), speed_ms=160 / 3.6,
                                load_filter_frequency=f_c, profile=prof)
            for f_c in (2.0, 0.0)}
    cmp = runs[2.0]
    assert abs(cmp.meta["load"] / mean - 1) <= 1e-9
    assert cmp.meta["load_profile"]["load_start"] == 60e3

    def spectrum(F):
        return cli_json(["spectrum", "--pad", "medium", "--damping", "causal", "--speed",
                         "160", "--load", repr(float(F))], capsys)
    # band power over the window: the ramp 0.5 .. 2.3 s by 6-point Gauss-Legendre, 40 kN after
    x, wts = np.polynomial.legendre.leggauss(6)
    ts = settle + (2.3 - settle) * (x + 1) / 2
    parts = [(w * (2.3 - settle) / 2 / window, spectrum(np.interp(tk, *CURVE)))
             for tk, w in zip(ts, wts)] + [((settle + window - 2.3) / window, spectrum(40e3))]
    at_mean = spectrum(mean)
    worst = {"quasi-stationary": 0.0, "at the mean": 0.0}
    for q in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        centre = parts[0][1]["band_centre"]
        qs = np.sqrt(sum(w * np.array(d[q]) ** 2 for w, d in parts))
        for name, ref in (("quasi-stationary", qs), ("at the mean", np.array(at_mean[q]))):
            ref = np.interp(cmp.band_centre, centre, ref)
            worst[name] = max(worst[name], float(np.abs(20 * np.log10(cmp.time_domain[q]
                                                                     / ref)).max()))
    instants = np.linspace(0.75, 1.75, 11)  # inside the settled interval, on the ramp
    level = {f_c: rail_level_error(r.run, instants, capsys) for f_c, r in runs.items()}
    got = {f_c: r.meta["static_curve"]["max_relative_deviation"] for f_c, r in runs.items()}
    print(f"compare --load-profile 60 -> 40 kN, mean {mean:.0f} N: worst band "
          f"{worst['quasi-stationary']:.3f} dB against the quasi-stationary spectrum, "
          f"{worst['at the mean']:.3f} dB against the one at the mean load; rail level vs "
          f"equilibrium (test / reported): filter 2 Hz {level[2.0]:.3%} / {got[2.0]:.3%}, "
          f"fixed-load model {level[0.0]:.3%} / {got[0.0]:.3%}")
    # measured 0.55 dB (31.5-40 Hz bands; one 2 s realisation: the fixed-load model's at a
    # constant load, 0.25 dB, plus the quasi-stationary approximation); 0.9 dB with the slow
    # part left in (the load drop leaks into the top bands of the wheel's velocity)
    assert worst["quasi-stationary"] <= 0.7
    assert level[2.0] <= 3e-3 and got[2.0] <= 3e-3  # measured 2.8e-4 and 2e-5
    assert level[0.0] >= 5e-3  # the fixed-load model misses the load drop (8e-3)
    assert abs(got[0.0] / level[0.0] - 1) <= 0.2  # the reported measure is the test's


def test_compare_cli_with_a_load_profile(tmp_path, capsys, fmus):
    """``compare --load-profile`` from the command line: today's keys plus the profile's,
    a window too short for the static curve said (not refused), bad combinations and a
    profile beyond the served loads refused naming the option."""
    prof = tmp_path / "p.csv"
    prof.write_text("time,load\n0,60000\n0.3,55000\n")
    args = ["compare", "--pad", "medium", "--speed", "160", "--window", "0.5", "--settle",
            "0.2", "--step", "1e-4", "--load-profile", str(prof), "--fmu",
            str(fmus["native"]), "--out", str(tmp_path / "cmp")]
    doc = cli_json(args + ["--load-filter-frequency", "2"], capsys)
    for key in ("band_centre", "time_domain", "difference_db", "max_abs_difference_db_31_5_630",
                "load", "load_profile", "load_filter_frequency", "static_curve"):
        assert key in doc
    assert doc["static_curve"]["max_relative_deviation"] is None
    assert any("too short" in w for w in doc["warnings"])
    t = np.linspace(0.2, 0.7, 100001)  # the analysed window; the profile held after 0.3 s
    mean = np.trapezoid(np.interp(t, [0.0, 0.3], [60e3, 55e3]), t) / 0.5
    assert abs(doc["load"] / mean - 1) <= 1e-9
    bad = tmp_path / "far.csv"
    bad.write_text("time,load\n0,60000\n0.3,160000\n")
    for extra, needle in ((["--load", "5e4"], "--load with --load-profile"),
                          (["--load-profile", str(bad)], "a load of the profile 160000 N is "
                                                         "outside")):
        capsys.readouterr()
        assert cli_main(args + extra) == 2
        assert needle in capsys.readouterr().err
