"""Load profiles for several wheels (issue 23 item 3): ``simulate --wheels N --spacing S
--load-profile FILE.csv`` with one load column per wheel, each wheel's static load
entering as its own free mass's motion and the multi-port PythonFMU's load filter
following each wheel's own load; the refusals.

Second methods: the finite-difference nonlinear beam under the two unequal loads
(``reference.fd_equilibrium_line``, as ``test_bogie_loads`` uses it; PythonFMU and native
FMU), the force balance
of a rigid wheel at rest (``F_j = Q_j``).
"""
import json

import numpy as np
import pytest

from railtrack.cli import main as cli_main
from railtrack.errors import ParameterError
from railtrack.frequency.multiwheel import wheel_positions
from railtrack.timedomain.loadprofile import read_load_profile
from reference import fd_wheel_deflections

X = wheel_positions(2, 2.5)  # the layout whose load grid is stored in models/load_fits
PAD = "medium"
# wheel 1 ramps 50 -> 40 kN from 0.2 to 1.2 s, wheel 2 stays at 45 kN
PROFILE = "time,load_1,load_2\n0,50000,45000\n0.2,50000,45000\n1.2,40000,45000\n"
END, SETTLE = 1.2, 9.24 / (2 * np.pi * 2.0)  # the ramp's end; the 2 Hz filter's settling


def _fd_w0(params, loads):
    """Per-wheel w0 of the finite-difference nonlinear beam under ``loads`` (N) at X."""
    return fd_wheel_deflections(params.variant(PAD).law, params.EI, X, loads)


def _args(prof, out, *extra):
    return ["simulate", "--wheels", "2", "--spacing", "2.5", "--pad", PAD,
            "--load-profile", str(prof), "--roughness", "harmonic", "--frequency", "100",
            "--amplitude", "1e-9", "--duration", "2.2", "--step", "2e-4",
            "--output-interval", "0.01", "--out", str(out), *extra]


@pytest.fixture(scope="module")
def profile_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("wheels_profile") / "p.csv"
    path.write_text(PROFILE)
    return path


@pytest.fixture(scope="module", params=["python", "native"])
def run(profile_csv, request):
    out = profile_csv.parent / f"run_{request.param}.csv"
    assert cli_main(_args(profile_csv, out, "--load-filter-frequency", "2",
                          "--fmu", request.param)) == 0
    return (np.genfromtxt(out, delimiter=",", names=True),
            json.loads(out.with_suffix(".json").read_text()))


def test_each_wheel_follows_its_own_profile_to_the_fd_beam(run, params):
    """Wheel 1 50 -> 40 kN beside wheel 2 at 45 kN, load filter 2 Hz (PythonFMU and native
    FMU), h = 0.2 ms, 1e-9 m roughness at 100 Hz: after the filter settles (0.74 s past the
    ramp's end) each
    ``rail_displacement_J`` against the finite-difference beam under 40 and 45 kN, and each
    wheel at rest on its own load (``contact_force_J`` = ``wheel_load_J``); at the start
    the rail is at the beam under 50 and 45 kN."""
    table, side = run
    assert np.array_equal(table["wheel_load_1"][[0, -1]], [50e3, 40e3])
    assert np.all(table["wheel_load_2"] == 45e3)
    settled = table["time"] >= END + SETTLE
    ref_end, ref_start = _fd_w0(params, (40e3, 45e3)), _fd_w0(params, (50e3, 45e3))
    err = max(float(np.max(np.abs(table[f"rail_displacement_{j + 1}"][settled] / ref_end[j]
                                  - 1))) for j in range(2))
    start = max(abs(table[f"rail_displacement_{j + 1}"][0] / ref_start[j] - 1)
                for j in range(2))
    force = max(float(np.max(np.abs(table[f"contact_force_{j + 1}"][settled]
                                    / table[f"wheel_load_{j + 1}"][settled] - 1)))
                for j in range(2))
    # the two wheels' ends differ by far more than the tolerance: a swap would be seen
    assert abs(ref_end[0] / ref_end[1] - 1) > 20 * 5e-5
    print(f"{side.get('fmu')}: two wheels under a profile: rail level {err:.2e} from the FD beam after the "
          f"filter settles (start {start:.2e}); force against the load {force:.2e}")
    assert err <= 5e-5  # measured 7.7e-6 (the FMU's static rule 7e-6, the FD beam's 1.5e-6)
    assert start <= 2e-5  # measured 3.5e-6
    assert force <= 2e-5  # measured 3.4e-6
    assert side["load_filter_frequency"] == 2.0
    assert side["wheel_static_loads"] == [50e3, 45e3] and side["static_load"] == 47.5e3
    lp = side["load_profile"]
    assert lp["load_start"] == [50e3, 45e3] and lp["load_min"] == [40e3, 45e3]
    assert side["columns"]["wheel_load_1"].startswith("N")


@pytest.mark.parametrize("kind", ["python", "native"])
def test_the_load_filter_ends_on_the_fd_beam_at_a_1ms_step(profile_csv, params, kind):
    """The same profile at h = 1 ms (a host's step): each wheel ends within 2e-5 of the
    finite-difference beam under 40 and 45 kN (the coupling's free response holds the start
    forces; holding the static loads instead, the load-following track settled 1.3e-3 off)."""
    out = profile_csv.parent / f"run_1ms_{kind}.csv"
    args = _args(profile_csv, out, "--load-filter-frequency", "2", "--fmu", kind)
    args[args.index("--step") + 1] = "1e-3"
    assert cli_main(args) == 0
    table = np.genfromtxt(out, delimiter=",", names=True)
    ref = _fd_w0(params, (40e3, 45e3))
    err = max(abs(table[f"rail_displacement_{j + 1}"][-1] / ref[j] - 1) for j in range(2))
    print(f"{kind}: two wheels at 1 ms, rail level {err:.1e} from the FD beam at the end")
    assert err <= 2e-5  # measured 7.4e-6 (the FMU's static rule 7e-6)


def test_json_is_alone_on_stdout_with_the_fmus_warning_on_stderr(profile_csv, capsys):
    """Unequal start loads make the native multi-port FMU log a warning through fmpy's
    default logger, which prints to stdout: during a command it goes to stderr, and
    ``--json`` leaves one JSON document on stdout."""
    out = profile_csv.parent / "run_json.csv"
    args = _args(profile_csv, out, "--fmu", "native", "--json")
    args[args.index("--duration") + 1] = "0.05"
    capsys.readouterr()
    assert cli_main(args) == 0
    got = capsys.readouterr()
    assert json.loads(got.out)["metadata"] == str(out.with_suffix(".json"))
    assert "per-wheel loads: the dynamic model is the common-load one" in got.err, got.err


def test_one_load_column_applies_to_every_wheel_and_others_are_refused(tmp_path):
    """``time,load`` gives every wheel that load; 3 columns for 2 wheels are refused naming
    the file and the count."""
    one = tmp_path / "one.csv"
    one.write_text("time,load\n0,50000\n1,40000\n")
    prof = read_load_profile(one, 2)
    assert prof.n_wheels == 2 and np.array_equal(prof.load[:, 0], prof.load[:, 1])
    three = tmp_path / "three.csv"
    three.write_text("time,load_1,load_2,load_3\n0,5e4,5e4,5e4\n")
    with pytest.raises(ParameterError, match=r"three.csv: 3 load columns for 2 wheels"):
        read_load_profile(three, 2)


@pytest.mark.parametrize("text, extra, needle", [
    ("time,load_1,load_2\n0,70000,40000\n", ["--fmu", "python"],
     "--load-profile {p}: the multi-port FMU refused the start loads static_load[j] = "
     "70000, 40000 N"),
    (PROFILE, ["--load", "5e4"], "--load with --load-profile"),
    ("time,load_1,load_2,load_3\n0,5e4,5e4,5e4\n", [], "3 load columns for 2 wheels"),
])
def test_refusals_name_the_option(tmp_path, capsys, text, extra, needle):
    """Start loads beyond ±25 % of their mean (the FMU's refusal), ``--load`` beside a
    profile, a wrong column count: one line on
    stderr naming the option, exit status 2."""
    prof = tmp_path / "p.csv"
    prof.write_text(text)
    capsys.readouterr()
    assert cli_main(_args(prof, tmp_path / "run.csv", *extra)) == 2
    err = capsys.readouterr().err
    assert needle.format(p=prof) in err, err
    assert "Traceback" not in err and not (tmp_path / "run.csv").exists()
