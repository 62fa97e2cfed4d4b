"""``compare --wheels N --spacing S --load-profile FILE.csv [--load-filter-frequency HZ]``
(issue 23 item 3, a bogie): each wheel under its own static-load profile on the multi-port
FMU, the bands against the bogie's frequency domain at one common load (the mean of the
wheels' window means), and ``static_curve``: each wheel's rail level against the static
equilibrium of the nonlinear rail under the unequal loads along the profile; the refusals.

Second methods: the window means by quadrature here; ``spectrum --wheels 2 --load`` (the
CLI) at that mean; the finite-difference nonlinear beam under the two unequal loads
(``reference.fd_wheel_deflections``) at the test's own smoothed contact forces.
"""
import json

import numpy as np
import pytest

from railtrack.cli import main as cli_main
from railtrack.frequency.multiwheel import wheel_positions
from railtrack.timedomain.compare import compare_random_wheels
from railtrack.timedomain.loadprofile import read_load_profile
from reference import fd_wheel_deflections

X = wheel_positions(2, 2.5)  # the layout whose load grid is stored in models/load_fits
PAD = "medium"
# wheel 1 ramps 50 -> 40 kN from 0.2 s to the run's end (no kink within the smoothing of
# the settled interval), wheel 2 stays at 45 kN
KNOTS = ([0.0, 0.2, 1.9], [[50e3, 45e3], [50e3, 45e3], [40e3, 45e3]])
PROFILE = "time,load_1,load_2\n" + "".join(
    f"{t:g},{a:g},{b:g}\n" for t, (a, b) in zip(KNOTS[0], KNOTS[1]))
WINDOW, SETTLE = 1.6, 0.3  # the 2 Hz filter settled from 0.735 to 1.165 s


def cli_json(argv, capsys):
    capsys.readouterr()
    assert cli_main(argv + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)  # the FMU's log on stderr: pure JSON


@pytest.fixture(scope="module")
def profile_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("compare_wheels_profile") / "p.csv"
    path.write_text(PROFILE)
    return path


@pytest.fixture(scope="module")
def runs(params, profile_csv):
    """The load-following model (PythonFMU, 2 Hz) and the fixed-load one (native, 0 Hz)."""
    prof = read_load_profile(profile_csv, 2)
    return {f_c: compare_random_wheels(params, X, PAD, WINDOW, SETTLE, 1e-4, 0, kind,
                                       speed_ms=160 / 3.6, profile=prof,
                                       load_filter_frequency=f_c)
            for f_c, kind in ((2.0, "python"), (0.0, "native"))}


def _window_mean(j):
    t = np.linspace(SETTLE, SETTLE + WINDOW, 200001)
    q = np.interp(t, KNOTS[0], np.array(KNOTS[1])[:, j])
    return float(np.trapezoid(q, t) / WINDOW)


def test_bands_against_the_bogie_frequency_domain_at_the_mean_load(runs, capsys):
    """Random roughness, 160 km/h, 1.6 s window: the common load is the mean of the wheels'
    window means (quadrature here), and every per-wheel band 31.5-630 Hz of force, wheel
    and rail velocity of the load-following run is within 1 dB of ``spectrum --wheels 2
    --load <mean> --damping causal`` (the fixed-load bogie compare: 0.26 dB,
    tests/README.md)."""
    centre, res, run, meta = runs[2.0]
    mean = 0.5 * (_window_mean(0) + _window_mean(1))
    assert abs(meta["load"] / mean - 1) <= 1e-9
    assert meta["load_profile"]["mean_load"] == pytest.approx(
        [_window_mean(0), _window_mean(1)], rel=1e-9)
    assert "not in the frequency domain" in meta["load_profile"]["note"]
    fd = cli_json(["spectrum", "--pad", PAD, "--wheels", "2", "--spacing", "2.5",
                   "--damping", "causal", "--speed", "160", "--load", repr(mean)], capsys)
    worst = 0.0
    for q in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        for j in range(2):
            ref = np.interp(centre, fd["band_centre"], np.array(fd[q])[j])
            worst = max(worst, float(np.abs(20 * np.log10(res["time_domain"][q][j]
                                                          / ref)).max()))
            # the comparison's own frequency domain is that spectrum (the same load)
            assert np.max(np.abs(res["causal"][q][j] / ref - 1)) <= 1e-9
    print(f"compare --wheels 2 --load-profile, common load {mean:.0f} N: worst band "
          f"{worst:.3f} dB")
    # measured 0.55 dB (the 31.5 and 63 Hz bands of one 1.6 s realisation: the mean load is
    # a small-variation approximation, 1.0 dB for one wheel under 60 -> 40 kN)
    assert worst <= 1.0


def smoothed(x, h, T=0.25):
    """Two centred moving averages over ``T`` s (triangular, no lag): the dynamic response
    (>= 20 Hz) to 4e-5 (sinc^2 twice), 0.1 s left 1e-3 of the rail level in."""
    k = int(round(T / h))
    box = np.ones(k) / k
    return np.convolve(np.convolve(x, box, "same"), box, "same")


def rail_level_errors(params, run, instants):
    """Per wheel, the largest ``|mean w_j / w0_j(mean F_1, mean F_2) - 1|`` at ``instants``
    (s): the test's own smoothing, the finite-difference beam under the two loads."""
    h = run.time[1] - run.time[0]
    w = np.column_stack([smoothed(run.rail_displacement[:, j], h) for j in range(2)])
    F = np.column_stack([smoothed(run.contact_force[:, j], h) for j in range(2)])
    law = params.variant(PAD).law
    err = np.zeros(2)
    for i in np.searchsorted(run.time, instants):
        ref = fd_wheel_deflections(law, params.EI, X, F[i])
        err = np.maximum(err, np.abs(w[i] / ref - 1))
    return err


INSTANTS = np.linspace(0.75, 1.15, 9)  # inside the settled interval, on wheel 1's ramp


def test_each_wheel_follows_the_fd_beam_under_the_unequal_loads(params, runs):
    """The run itself (no ``static_curve``): the rail level under each wheel against the
    finite-difference nonlinear beam under the two unequal quasi-static loads at 9 instants
    on the ramp (the test's own moving averages): within 0.1 % with the load filter (the
    multi-port static rule at a 6 % spread), and the fixed-load model (linearised about
    50 / 45 kN) misses wheel 1's drop."""
    level = {f_c: rail_level_errors(params, r[2], INSTANTS) for f_c, r in runs.items()}
    print(f"rail level per wheel against the FD beam: filter 2 Hz {level[2.0]}, fixed-load "
          f"{level[0.0]}")
    assert max(level[2.0]) <= 1e-3  # measured
    assert level[0.0][0] >= 2 * max(level[2.0])


def test_static_curve_per_wheel_is_the_fd_beams(params, runs):
    """The reported ``static_curve`` per wheel against the test's own estimate (moving
    averages and the finite-difference beam under the two loads, at 9 instants of the
    settled interval): wheel 1 within 30 % of it with and without the load filter (the
    reported maximum is at the interval's end, 15 ms past the last instant), wheel 2 (at
    a constant load, moved only through the rail) small in both."""
    level = {f_c: rail_level_errors(params, r[2], INSTANTS) for f_c, r in runs.items()}
    curve = {f_c: r[3]["static_curve"] for f_c, r in runs.items()}
    got = {f_c: [w["max_relative_deviation"] for w in c["wheels"]] for f_c, c in curve.items()}
    print(f"static curve per wheel (test / reported): filter 2 Hz {level[2.0]} / {got[2.0]}, "
          f"fixed-load {level[0.0]} / {got[0.0]}")
    for f_c, c in curve.items():
        assert c["from_time"] <= INSTANTS[0] and c["to_time"] >= INSTANTS[-1]
        assert [w["wheel"] for w in c["wheels"]] == [1, 2]
        assert c["max_relative_deviation"] == max(got[f_c])
        assert abs(got[f_c][0] / level[f_c][0] - 1) <= 0.3
        assert got[f_c][1] <= 2e-4 and level[f_c][1] <= 2e-4
    assert max(got[2.0]) <= 1e-3


def test_compare_cli_wheels_with_a_profile(tmp_path, profile_csv, capsys):
    """From the command line, the native multi-port FMU's load-following model: today's
    keys plus the profile's, the common load and the per-wheel static curve in the text
    table; a window too short for the static curve said (not refused)."""
    args = ["compare", "--pad", PAD, "--wheels", "2", "--spacing", "2.5", "--speed", "160",
            "--window", "0.3", "--settle", "0.2", "--step", "1e-4", "--load-profile",
            str(profile_csv), "--load-filter-frequency", "2", "--fmu", "native"]
    doc = cli_json(args, capsys)
    for key in ("band_centre", "time_domain", "difference_db", "max_abs_difference_db_31_5_630",
                "load", "load_profile", "load_filter_frequency", "static_curve", "positions"):
        assert key in doc
    assert doc["load_filter_frequency"] == 2.0 and doc["wheel_static_loads"] == [50e3, 45e3]
    assert doc["static_curve"]["max_relative_deviation"] is None
    assert any("too short" in w for w in doc["warnings"])
    capsys.readouterr()
    assert cli_main(args) == 0
    text = capsys.readouterr().out
    assert "frequency domain at one common load" in text and "not in it" in text


@pytest.mark.parametrize("text, extra, needle", [
    ("time,load_1,load_2,load_3\n0,5e4,5e4,5e4\n", [], "3 load columns for 2 wheels"),
    (PROFILE, ["--load", "5e4"], "--load with --load-profile"),
    ("time,load_1,load_2\n0,70000,40000\n", ["--fmu", "python"],
     "the multi-port FMU refused the start loads static_load[j] = 70000, 40000 N"),
])
def test_refusals_name_the_option(tmp_path, capsys, text, extra, needle):
    """A wrong column count, ``--load`` beside a profile, start loads beyond ±25 % of their
    mean: one line on stderr naming the option, exit status 2."""
    prof = tmp_path / "p.csv"
    prof.write_text(text)
    capsys.readouterr()
    assert cli_main(["compare", "--pad", PAD, "--wheels", "2", "--spacing", "2.5",
                     "--window", "0.3", "--settle", "0.2", "--load-profile", str(prof),
                     *extra]) == 2
    err = capsys.readouterr().err
    assert needle in err, err
    assert "Traceback" not in err
