"""Failure behaviour, round three (issue 24), items 4-8: options, outputs and messages;
each test reproduces one defect first (items 1-3: ``test_failures_24.py``).

Item numbers of the issue are in the test names. Refusals go through the command line:
exit status 2, one line ``railtrack: error: ...``, no traceback.
"""
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.errors import ParameterError
from railtrack.track.parameters import DEFAULT_PARAMS, load_parameters
from test_failures import fails  # exit 2, one line 'railtrack: error: ...', no traceback

REPO = Path(__file__).resolve().parents[1]


# --- 5: options that change nothing; unknown keys ----------------------------------------

SIM = ["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
       "--duration", "0.002", "--step", "1e-5", "--in-process"]


@pytest.fixture
def no_run(monkeypatch):
    import railtrack.timedomain.cosim
    import railtrack.timedomain.compare

    def ran(*a, **k):
        raise AssertionError("the run started before the refusal")
    monkeypatch.setattr(railtrack.timedomain.cosim, "simulate", ran)
    monkeypatch.setattr(railtrack.timedomain.compare, "compare_random", ran)


@pytest.mark.parametrize("argv, needles", [
    (SIM + ["--tolerance", "1e-9"], ["--tolerance 1e-09", "changes nothing"]),
    (["compare", "--pad", "medium", "--step", "1e-4", "--tolerance", "0.001"],
     ["--tolerance 0.001", "changes nothing"]),
    (["demo", "--tolerance", "0.001"], ["--tolerance 0.001 changes nothing in demo"]),
    (SIM + ["--seed", "3"], ["--seed applies to --roughness random only"]),
    (SIM + ["--defect", "dip"], ["--defect applies to --roughness defect only"]),
    (SIM + ["--length", "0.1"], ["--length applies to --roughness defect only"]),
    (SIM + ["--ramp", "0.01"], ["--duration 0.002 s is shorter than the fade-in --ramp 0.01"]),
])
def test_5_options_that_change_nothing_are_refused(tmp_path, capsys, no_run, argv, needles):
    argv = argv + ["--out", str(tmp_path / ("r.csv" if argv[0] == "simulate" else "c"))]
    fails(capsys, argv, *needles)
    assert not list(tmp_path.iterdir()) or argv[0] != "simulate"


def test_5_a_default_ramp_longer_than_the_run_is_said(tmp_path, capsys):
    """The default fade-in of random roughness (0.05 s) over a shorter run: run as before
    (outputs unchanged), with a warning on stderr; an explicit --ramp is refused above."""
    assert main(["simulate", "--pad", "medium", "--roughness", "random", "--duration", "0.01",
                 "--step", "1e-4", "--in-process", "--out", str(tmp_path / "r.csv"),
                 "--json"]) == 0
    assert ("warning: --duration 0.01 s is shorter than the fade-in --ramp 0.05 s (the default"
            in capsys.readouterr().err)


def test_5_a_duration_between_steps_is_rounded_and_said(tmp_path, capsys):
    """0.0205 s at --step 1e-3 was cut silently; now the run says what it ran."""
    out = tmp_path / "r.csv"
    assert main(SIM[:7] + ["--duration", "0.0205", "--step", "1e-3", "--in-process",
                           "--out", str(out), "--json"]) == 0
    o, err = capsys.readouterr()
    doc = json.loads(o)
    assert "--duration 0.0205 s is not a whole number of --step 0.001 s: running" in err, err
    assert f"running {doc['steps']} steps, {doc['duration']:.12g} s" in err, err
    # a whole number of steps: nothing said (0.02 / 1e-3 = 20.000000000000004 in floats)
    assert main(SIM[:7] + ["--duration", "0.02", "--step", "1e-3", "--in-process", "--out",
                           str(out), "--json"]) == 0
    assert "whole number" not in capsys.readouterr().err


def test_5_defaults_of_the_defect_options_are_unchanged(tmp_path, capsys):
    """--seed/--defect/--length no longer have argparse defaults (so that giving them for
    another kind is seen); the run without them is the one before: a flat of 0.05 m."""
    out = tmp_path / "d.csv"
    assert main(["simulate", "--pad", "medium", "--roughness", "defect", "--duration", "0.01",
                 "--step", "1e-4", "--in-process", "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert (meta["defect"], meta["length"]) == ("flat", 0.05)


@pytest.fixture
def models(tmp_path):
    dst = tmp_path / "models"
    shutil.copytree(DEFAULT_PARAMS.parent, dst)
    return dst


@pytest.mark.parametrize("old, new, needles", [
    ("f_viscous = 100.0    # Hz", "f_viscus = 30.0    # Hz",
     ["unknown key 'damping.pad.f_viscus'", "did you mean 'damping.pad.f_viscous'"]),
    ("speed_kmh = 160.0", "speed_kph = 160.0\nspeed_kmh = 160.0",
     ["unknown key 'operation.speed_kph'", "did you mean 'operation.speed_kmh'"]),
    ("[ballast]", "[balast]\nC_H = 1.0\n[ballast]", ["unknown key 'balast'",
                                                    "did you mean 'ballast'"]),
])
def test_5_an_unknown_key_in_a_parameter_file_is_refused(models, capsys, old, new, needles):
    f = models / DEFAULT_PARAMS.name
    text = f.read_text()
    assert old in text
    f.write_text(text.replace(old, new, 1))
    fails(capsys, ["equilibrium", "--pad", "medium", "--params", str(f)], *needles)


def test_5_the_keys_of_the_discrete_support_model_are_known(models):
    """rail.A, rail.G, rail.kappa, rail.eta (the discrete-support model's) load, and a typo
    among them is refused naming the nearest known key."""
    f = models / DEFAULT_PARAMS.name
    p = load_parameters(f)
    assert (p.A, p.G, p.kappa, p.eta_rail) == (76.70e-4, 81e9, 0.4, 0.02)
    f.write_text(f.read_text().replace("\nkappa", "\nkapa", 1))
    with pytest.raises(ParameterError, match=r"unknown key 'rail.kapa' \(did you mean "
                       r"'rail.kappa'\?\)"):
        load_parameters(f)


def test_5_equilibrium_profile_is_printed_without_json(capsys):
    """--profile N printed no profile without --json; now a table of N rows x, w that is
    the JSON's."""
    assert main(["equilibrium", "--pad", "medium", "--profile", "5", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert main(["equilibrium", "--pad", "medium", "--profile", "5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["x[m]", "w[m]"] and len(lines) == 7
    table = np.array([[float(v) for v in ln.split()] for ln in lines[2:]])
    np.testing.assert_allclose(table[:, 0], doc["x"], rtol=1e-5)
    np.testing.assert_allclose(table[:, 1], doc["w"], rtol=1e-5)


# --- 4: results outside the model say so -------------------------------------------------

def _json_and_err(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out), err


def test_4_metres_typed_for_millimetres_are_refused(tmp_path, capsys, no_run):
    """--amplitude 1 exited 0 with the rail at 899 mm, 829 MN and the wheel at 206 m/s."""
    fails(capsys, SIM + ["--amplitude", "1", "--out", str(tmp_path / "r.csv")],
          "--amplitude must be at most 0.01 m")
    fails(capsys, ["simulate", "--pad", "medium", "--roughness", "defect", "--depth", "0.5",
                   "--duration", "0.05", "--step", "1e-4", "--in-process", "--out",
                   str(tmp_path / "r.csv")], "--depth must be at most 0.01 m")


def test_4_a_rail_deflection_past_the_limit_is_warned_in_every_output(tmp_path, capsys):
    """A 1 mm x 0.5 m dip gave 7.3 mm against the 1.717 mm limit without a word. The
    warning's figure is the CSV's largest rail displacement; the limit is equilibrium's."""
    lim, _ = _json_and_err(capsys, ["equilibrium", "--pad", "medium", "--json"])
    out = tmp_path / "dip.csv"
    doc, err = _json_and_err(capsys, [
        "simulate", "--pad", "medium", "--roughness", "defect", "--defect", "dip", "--depth",
        "1e-3", "--length", "0.5", "--duration", "0.05", "--step", "1e-4", "--in-process",
        "--out", str(out), "--json"])
    rail = np.genfromtxt(out, delimiter=",", names=True)["rail_displacement"]
    assert rail.max() > lim["w_limit"]  # the run does leave the model
    text = (f"the rail deflection reaches {rail.max() * 1e3:.4g} mm, beyond the applicability "
            f"limit {lim['w_limit'] * 1e3:.4g} mm")
    assert f"railtrack: warning: {text}" in err
    meta = json.loads(out.with_suffix(".json").read_text())
    assert [w[:len(text)] for w in doc["warnings"]] == [text] == \
        [w[:len(text)] for w in meta["warnings"]]
    # within the model: an empty list, nothing on stderr
    doc, err = _json_and_err(capsys, SIM + ["--out", str(out), "--json"])
    assert doc["warnings"] == [] and "warning" not in err


def test_4_speeds_beyond_any_train_are_refused(tmp_path, capsys, no_run):
    fails(capsys, ["spectrum", "--pad", "medium", "--speed", "1e9"],
          "--speed must be at most 500 km/h")
    fails(capsys, SIM + ["--speed", "501", "--out", str(tmp_path / "r.csv")],
          "--speed must be at most 500 km/h")
    doc, _ = _json_and_err(capsys, ["spectrum", "--pad", "medium", "--speed", "500", "--json"])
    assert doc["speed_kmh"] == pytest.approx(500, rel=1e-12)


def test_4_a_dynamic_force_above_the_static_load_is_refused_a_third_warned(capsys):
    """spectrum --load 1 gave 6.1 kN rms under a 1 N static load. The total rms over the
    bands is recomputed here from the JSON's band values."""
    fails(capsys, ["spectrum", "--pad", "medium", "--load", "1000"],
          "under a static load of 1000 N: the contact must open")
    doc, err = _json_and_err(capsys, ["spectrum", "--pad", "medium", "--load", "5000",
                                      "--json"])
    total = float(np.sqrt(np.sum(np.square(doc["contact_force_rms"]))))
    assert 5000 / 3 < total < 5000
    text = f"the dynamic contact force is {total:.4g} N rms over the bands under a static load"
    assert text in err and doc["warnings"][0].startswith(text)
    doc, err = _json_and_err(capsys, ["spectrum", "--pad", "medium", "--json"])
    assert doc["warnings"] == [] and err == ""


def _levels(path, exponents, level=0.0):
    """A levels table of exact 1/3-octave band centres 10^(x/10) m."""
    path.write_text("wavelength_m,level_db\n" + "".join(
        f"{10 ** (x / 10)!r},{level}\n" for x in exponents))
    return path


def test_4_a_levels_table_covering_no_band_is_refused(tmp_path, capsys):
    """Wavelengths in mm typed as m (31.6 m to 1000 m): at 160 km/h the bands 10-1000 Hz
    need 0.044 to 4.4 m. A table covering part of them is used with a warning."""
    mm_as_m = _levels(tmp_path / "mm.csv", range(15, 31))
    fails(capsys, ["spectrum", "--pad", "medium", "--roughness-levels", str(mm_as_m)],
          "none of them is covered")
    part = _levels(tmp_path / "part.csv", range(-10, 1))  # 0.1 m to 1 m
    doc, err = _json_and_err(capsys, ["spectrum", "--pad", "medium", "--roughness-levels",
                                      str(part), "--json"])
    assert "extrapolated" in err and "extrapolated" in doc["warnings"][0]


@pytest.mark.slow
def test_4_contact_loss_in_compare_is_flagged(tmp_path, capsys):
    """Contact lost (30 dB roughness in every band) yet compared with the linear frequency
    domain without a word; now warned, and flagged in the compare JSON and its file."""
    rough = _levels(tmp_path / "rough.csv", range(5, -21, -1), level=30.0)  # 3.2 m to 1 cm
    doc, err = _json_and_err(capsys, ["compare", "--pad", "medium", "--window", "0.2",
                                      "--settle", "0.1", "--roughness-levels", str(rough),
                                      "--out", str(tmp_path / "c"), "--json"])
    assert doc["contact_lost"] is True and len(doc["warnings"]) == 1
    assert "contact was lost" in doc["warnings"][0]
    assert "railtrack: warning: the contact was lost" in err
    saved = json.loads((tmp_path / "c" / "compare_medium.json").read_text())
    assert saved["contact_lost"] is True and saved["warnings"] == doc["warnings"]


# --- 6: every output says what it was computed with ----------------------------------------

@pytest.mark.parametrize("argv", [
    ["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "700", "--n", "3"],
    ["frf", "--pad", "stiff", "--fmin", "10", "--fmax", "700", "--n", "3", "--damping",
     "viscous"],
    ["spectrum", "--pad", "medium", "--speed", "120"],
    ["receptance", "--pad", "soft", "--fmin", "10", "--fmax", "700", "--n", "3", "--wheels",
     "2", "--spacing", "2.5"],
    ["spectrum", "--pad", "medium", "--wheels", "2", "--spacing", "2.5"],
])
def test_6_frequency_domain_outputs_name_what_they_were_computed_with(capsys, params, argv):
    doc, _ = _json_and_err(capsys, argv + ["--load", "80000", "--json"])
    pad = argv[argv.index("--pad") + 1]
    assert (doc["parameter_set"], doc["parameter_set_name"], doc["parameter_digest"]) == (
        params.source, params.name, params.digest)
    assert doc["load"] == 80000.0 and doc["pad"] == pad and doc["warnings"] == []
    assert doc["damping"] == (argv[argv.index("--damping") + 1] if "--damping" in argv
                              else "hysteretic")
    if argv[0] == "spectrum":
        assert doc["speed"] == pytest.approx(params.speed if "--speed" not in argv else
                                             120 / 3.6, rel=1e-12)
        assert doc["roughness_source"]["name"] == "parameter-set"
    if "--wheels" not in argv:  # the text table's '#' line (the CSV stays a plain table)
        code = main(argv + ["--load", "80000"])
        text = capsys.readouterr().out
        line = next(ln for ln in text.splitlines() if ln.startswith("# computed with"))
        assert f"parameter set {params.name} (digest {params.digest[:12]})" in line
        assert "load 80000 N" in line and f"pad {pad}" in line
        code = main(argv + ["--load", "80000", "--csv"])
        assert code == 0 and capsys.readouterr().out.splitlines()[0].startswith(
            "f[Hz]" if argv[0] != "spectrum" else "band_nominal[Hz]")


def test_6_the_study_summary_names_what_it_was_computed_with(tmp_path, capsys, params):
    out = tmp_path / "s.csv"
    assert main(["study", "--samples", "2", "--serial", "--speed", "100", "--out", str(out),
                 "--json"]) == 0
    capsys.readouterr()
    doc = json.loads(out.with_suffix(".summary.json").read_text())
    assert (doc["parameter_set_name"], doc["parameter_digest"]) == (params.name, params.digest)
    assert doc["load"] == params.load and doc["speed"] == pytest.approx(100 / 3.6, rel=1e-12)
    assert doc["damping"] == "hysteretic" and doc["roughness_source"]["name"] == "parameter-set"


# --- 7: messages that mislead ------------------------------------------------------------

@pytest.mark.parametrize("fmu", ["python", "native"])
def test_7_a_load_the_pad_serves_runs_through_the_fmu(tmp_path, capsys, fmu):
    """simulate --pad stiff --load 143e3 said "rebuild it ('railtrack build-fmu')", which
    does not help: 143 kN is beyond the range every pad serves (142.5 kN) but within the
    stiff pad's (143.6 kN), and the FMUs accept it. The FMU's static deflection there is
    the static equilibrium's (an independent nonlinear solve) to the fits' accuracy."""
    from railtrack.fmu.build import build_fmus
    path = build_fmus(tmp_path / "fmu", kinds=(fmu,))[fmu]
    eq, _ = _json_and_err(capsys, ["equilibrium", "--pad", "stiff", "--load", "143e3",
                                   "--json"])
    out = tmp_path / "s.csv"
    doc, _ = _json_and_err(capsys, [
        "simulate", "--pad", "stiff", "--load", "143e3", "--roughness", "harmonic",
        "--frequency", "100", "--amplitude", "1e-9", "--duration", "0.01", "--step", "1e-4",
        "--fmu", str(path), "--out", str(out), "--json"])
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["load"] == 143e3
    rail = np.genfromtxt(out, delimiter=",", names=True)["rail_displacement"]
    # measured 1.2e-4 relative (the load fits' static curve against the equilibrium)
    assert rail[0] == pytest.approx(eq["w0"], rel=1e-3)


def test_7_an_unserved_pad_on_several_wheels_names_the_pad_served(tmp_path, capsys, no_run,
                                                                 monkeypatch):
    """--pad soft --wheels 2 failed with a bare 'fmi2ExitInitializationMode failed
    (fatal)'; now refused before any build, naming the pad the bogie FMU serves."""
    import railtrack.fmu.build

    def ran(*a, **k):
        raise AssertionError("the build started before the refusal")
    for name in ("build_fmu", "build_fmus"):
        monkeypatch.setattr(railtrack.fmu.build, name, ran)
    fails(capsys, ["simulate", "--pad", "soft", "--wheels", "2", "--spacing", "2.5",
                   "--roughness", "harmonic", "--frequency", "100", "--duration", "0.01",
                   "--step", "1e-4", "--out", str(tmp_path / "s.csv")],
          "--pad soft", "serves pad medium only", "use --pad medium")
    fails(capsys, ["compare", "--pad", "stiff", "--wheels", "2", "--spacing", "2.5",
                   "--out", str(tmp_path / "c")], "serves pad medium only")


def test_7_a_build_killed_with_sigkill_is_cleaned_up_by_the_next(tmp_path):
    """kill -9 during build-fmu left /tmp/railtrack_native_* behind for good; the next
    build removes the folders of processes that are gone (not those of live ones)."""
    import signal
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "railtrack.cli", "build-fmu", "--out",
                             str(out)], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not list(tmp_path.glob("railtrack_*pid*")) and time.time() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    left = list(tmp_path.glob(f"railtrack_*pid{proc.pid}_*"))
    assert left, "the killed build left nothing to clean up (killed too late?)"
    live = tmp_path / f"railtrack_native_pid{os.getpid()}_live"  # this process: kept
    live.mkdir()
    res = subprocess.run([sys.executable, "-m", "railtrack.cli", "build-fmu", "--out",
                          str(out)], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr
    assert not [p for p in left if p.exists()] and live.is_dir()
    assert not list(tmp_path.glob(f"railtrack_*pid{proc.pid}_*"))


# --- 8: defect profiles against closed forms ------------------------------------------------

def _rounded_flat(t, depth, length, speed, start, radius=None):
    """The test's own profile: r = -(d/2)(1 - cos(2 pi s/L)) for 0 <= s <= L of travel
    s = V t - start, repeating every wheel circumference 2 pi R for a flat."""
    s = speed * np.asarray(t, dtype=float) - start
    if radius is not None:
        s = np.where(s >= 0, s % (2 * np.pi * radius), s)
    return np.where((s >= 0) & (s <= length),
                    -0.5 * depth * (1 - np.cos(2 * np.pi * s / length)), 0.0)


def _run_defect(tmp_path, capsys, *extra, duration="0.02", step="1e-5"):
    out = tmp_path / "defect.csv"
    doc, _ = _json_and_err(capsys, ["simulate", "--pad", "medium", "--roughness", "defect",
                                    *extra, "--duration", duration, "--step", step,
                                    "--in-process", "--out", str(out), "--json"])
    return doc, np.genfromtxt(out, delimiter=",", names=True), json.loads(
        out.with_suffix(".json").read_text())


def test_8_a_flat_is_the_rounded_flat_of_its_length(tmp_path, capsys, params):
    """--defect flat --length L on a wheel of radius R: a rounded (worn) flat, depth
    d = L²/(16 R) and the cosine shape, once per wheel revolution (2 pi R of travel).
    Geometry of this test's own: the chord (fresh flat) of length l has the sagitta
    R - sqrt(R² - l²/4) ≈ l²/(8 R), so the rounded flat of length L is as deep as the
    fresh flat of length L/sqrt(2), the rounded-flat model's relation (docs/model.md 7)."""
    R, V, L = params.wheel_radius, params.speed, 0.08
    fresh = R - np.sqrt(R ** 2 - (L / np.sqrt(2)) ** 2 / 4)
    # travel of 1.5 revolutions: two flats
    duration = 1.5 * 2 * np.pi * R / V
    _, rows, meta = _run_defect(tmp_path, capsys, "--length", str(L), duration=f"{duration:.6f}",
                                step="2e-5")
    # measured: 2e-3 relative between the small-angle relation and the exact sagitta
    assert meta["depth"] == pytest.approx(fresh, rel=5e-3)
    assert meta["depth"] == pytest.approx(L ** 2 / (16 * R), rel=1e-12)
    ref = _rounded_flat(rows["time"], L ** 2 / (16 * R), L, V, 0.05, R)
    assert ref.min() == pytest.approx(-L ** 2 / (16 * R), rel=1e-3)
    assert np.count_nonzero(np.diff((ref < 0).astype(int)) == 1) == 2  # two flats
    # the CSV's roughness column (12 digits) is the closed form
    np.testing.assert_allclose(rows["roughness"], ref, rtol=0, atol=1e-12 * L ** 2 / R)


def test_8_a_dip_is_the_cosine_dip_of_its_depth_and_length(tmp_path, capsys, params):
    V = params.speed
    _, rows, meta = _run_defect(tmp_path, capsys, "--defect", "dip", "--depth", "2e-4",
                                "--length", "0.3")
    assert (meta["depth"], meta["length"]) == (2e-4, 0.3)
    ref = _rounded_flat(rows["time"], 2e-4, 0.3, V, 0.05)
    assert ref.min() == pytest.approx(-2e-4, rel=1e-3)
    np.testing.assert_allclose(rows["roughness"], ref, rtol=0, atol=1e-15)


def test_8_the_largest_force_at_a_flat_matches_an_independent_integration(tmp_path, capsys,
                                                                         params):
    """The peak contact force at a 50 mm flat (the impact after the contact opens) from
    simulate (exact-exponential Hermite coupling, event bisection) against this test's own
    integration: scipy's implicit Radau method on the wheel mass, the Hertz law
    F = C_c max(δ, 0)^(3/2) and the fitted track ẋ = A x + B (F - Q), Δw = C x, with the
    rounded-flat profile computed here."""
    from scipy.integrate import solve_ivp
    from railtrack.statespace.fits import load_fit
    doc = load_fit(params, "medium")
    A = np.asarray(doc["A"], dtype=float)
    n = A.shape[0]
    B = np.asarray(doc["B"], dtype=float).reshape(n)
    C = np.asarray(doc["C"], dtype=float).reshape(n)
    assert float(np.asarray(doc["D"])) == 0.0
    M, Q, Cc, R, V = (params.wheel_mass, params.load, params.contact_constant,
                      params.wheel_radius, params.speed)
    L = 0.05
    d = L ** 2 / (16 * R)
    delta0 = (Q / Cc) ** (2 / 3)

    def force(y, t):
        comp = delta0 + y[n] - C @ y[:n] + float(_rounded_flat(t, d, L, V, 0.05, R))
        return Cc * max(comp, 0.0) ** 1.5

    def rhs(t, y):
        F = force(y, t)
        return np.concatenate([A @ y[:n] + B * (F - Q), [y[n + 1], (Q - F) / M]])

    sol = solve_ivp(rhs, (0.0, 0.012), np.zeros(n + 2), method="Radau", rtol=1e-10,
                    atol=1e-14, max_step=1e-6, dense_output=True)
    assert sol.success
    summary, rows, meta = _run_defect(tmp_path, capsys, "--length", str(L), duration="0.012",
                                      step="1e-5")
    t = rows["time"]
    F_ref = np.array([force(y, ti) for ti, y in zip(t, sol.sol(t).T)])
    assert summary["contact_lost"] and F_ref.min() == 0.0  # both see the contact open
    peak = F_ref.max()
    assert peak > 2.5 * Q  # the impact after the flat (~267 kN)
    # at every row; measured 3.0e-7 of the peak (1.2e-8 at --step 2e-6)
    assert np.abs(rows["contact_force"] - F_ref).max() <= 2e-6 * peak
    assert summary["max_contact_force"] == pytest.approx(peak, rel=2e-6)
    assert t[np.argmax(rows["contact_force"])] == t[np.argmax(F_ref)]


@pytest.mark.parametrize("argv", [
    ["compare", "--pad", "medium"],
    ["study", "--samples", "2", "--serial"],
    ["simulate", "--pad", "medium", "--roughness", "random", "--duration", "0.1", "--step",
     "1e-4", "--in-process"],
])
def test_4_every_command_refuses_a_levels_table_covering_no_band(tmp_path, capsys, no_run,
                                                                argv):
    mm_as_m = _levels(tmp_path / "mm.csv", range(15, 31))
    out = tmp_path / ("c" if argv[0] == "compare" else "o.csv")
    fails(capsys, argv + ["--roughness-levels", str(mm_as_m), "--out", str(out)],
          "none of them is covered")
