"""Failure behaviour, round three (issue 24): each test reproduces one defect first.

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


@pytest.fixture
def other_set(tmp_path):
    """A copy of models/ under another name: the same fits (name is in neither the causal
    nor the fit digest) but another parameter digest, so its FMU is another set's."""
    dst = tmp_path / "other_models"
    shutil.copytree(DEFAULT_PARAMS.parent, dst)
    f = dst / DEFAULT_PARAMS.name
    f.write_text(f.read_text().replace('name = "uic60_cfr"', 'name = "other_set"', 1))
    p = load_parameters(f)
    assert p.digest != load_parameters().digest
    return p


# --- 1: the shared FMU cache -----------------------------------------------------------

_RUN_B = """
import sys, time
from pathlib import Path
import railtrack.timedomain.cosim as c
from railtrack.track.parameters import load_parameters
c.DEFAULT_OUT = Path(sys.argv[1])
p = load_parameters(sys.argv[2])
print("trying", flush=True)
t = c.open_track_fmu(p, lambda: c.resolve_fmu(p, "python"), "medium")
print("done", t.parameter_digest == p.digest, flush=True)
t.close()
"""


def test_1_a_run_holding_the_cache_is_not_replaced_under_it(tmp_path, monkeypatch, params,
                                                            other_set):
    """While one run checks, builds and unpacks fmu_build/RailTrack.fmu, another run of
    another parameter set waits: before the fix it rebuilt the file in between, and the
    first run stepped the second set's model (4 of 6 rounds in the issue)."""
    import railtrack.timedomain.cosim as cosim
    cache = tmp_path / "cache"
    monkeypatch.setattr(cosim, "DEFAULT_OUT", cache)
    with cosim.build_lock():
        path = cosim.resolve_fmu(params, "python")  # run A: the cache holds A's FMU
        b = subprocess.Popen([sys.executable, "-c", _RUN_B, str(cache), other_set.source],
                             cwd=REPO, stdout=subprocess.PIPE, text=True)
        assert b.stdout.readline().strip() == "trying"
        time.sleep(4.0)  # B's check + rebuild takes ~1.5 s when it is not held back
        assert b.poll() is None, "the other run did not wait for the cache lock"
        assert cosim._fmu_identity(path)[1] == params.digest
        track = cosim.TrackFMU(path, "medium")  # A unpacks its own model
    try:
        assert track.parameter_digest == params.digest
    finally:
        track.close()
    out, _ = b.communicate(timeout=120)
    assert out.strip() == "done True"  # B then rebuilt and stepped its own
    assert cosim._fmu_identity(path)[1] == other_set.digest


def test_1_a_model_replaced_before_loading_is_reloaded(tmp_path, monkeypatch, params,
                                                       other_set):
    """The digest of the unpacked FMU is checked after loading: a file replaced by a
    process that ignores the lock is rebuilt once; twice is an error, never a silent
    run of the other set's model."""
    import railtrack.timedomain.cosim as cosim
    from railtrack.errors import RailtrackError
    from railtrack.fmu.build import build_fmu
    monkeypatch.setattr(cosim, "DEFAULT_OUT", tmp_path / "cache")
    foreign = build_fmu(tmp_path / "b", other_set.source)
    calls = []

    def resolve():  # the first look finds the other set's FMU in place
        calls.append(1)
        return foreign if len(calls) == 1 else cosim.resolve_fmu(params, "python")

    track = cosim.open_track_fmu(params, resolve, "medium")
    try:
        assert track.parameter_digest == params.digest and len(calls) == 2
    finally:
        track.close()
    with pytest.raises(RailtrackError, match="was replaced while it was loaded"):
        cosim.open_track_fmu(params, lambda: foreign, "medium")


def test_1_every_fmu_kind_carries_its_parameter_digest(fmu_folders, params):
    """What the check after loading reads: the PythonFMU's fits and the native FMUs' model
    description (before, the native FMUs carried none, so a replaced one went unnoticed)."""
    from railtrack.timedomain.cosim import _unpacked_digest
    for kind, (_, folder) in fmu_folders.items():
        assert _unpacked_digest(folder) == params.digest, kind


def test_1_concurrent_simulate_runs_each_step_their_own_model(tmp_path, params, other_set):
    """Two ``simulate`` runs of different parameter sets started together on one cache:
    each sidecar's ``fmu_parameter_digest`` (read from the FMU as unpacked) is its own
    ``parameter_digest``."""
    cache = tmp_path / "cache"
    script = ("import sys; from pathlib import Path; import railtrack.timedomain.cosim as c; "
              "c.DEFAULT_OUT = Path(sys.argv[1]); from railtrack.cli import main; "
              "sys.exit(main(sys.argv[2:]))")
    for rnd in range(2):
        procs = []
        for k, p in enumerate((params, other_set)):
            out = tmp_path / f"r{rnd}_{k}.csv"
            procs.append((subprocess.Popen(
                [sys.executable, "-c", script, str(cache), "simulate", "--params", p.source,
                 "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
                 "--duration", "0.002", "--step", "1e-4", "--out", str(out), "--json"],
                cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True),
                out, p))
        for proc, out, p in procs:
            _, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, err
            meta = json.loads(out.with_suffix(".json").read_text())
            assert meta["parameter_digest"] == p.digest
            assert meta["fmu_parameter_digest"] == p.digest


# --- 2: a long step ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def fmu_folders(tmp_path_factory):
    """The three FMUs built fresh from the sources, unpacked: ``{kind: (md, folder)}``."""
    from fmpy import extract, read_model_description
    from railtrack.fmu.build import build_fmus
    out = tmp_path_factory.mktemp("fmus")
    built = build_fmus(out)
    return {k: (read_model_description(str(p)), extract(str(p), str(out / f"x_{k}")))
            for k, p in built.items()}


def _slave(fmu_folders, kind, **start):
    """An initialised instance (pad medium, Real parameters ``start``): ``(fmu, vr, set,
    get)`` with the FMI 2.0 / 3.0 setter and getter of Reals."""
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave
    md, folder = fmu_folders[kind]
    v3 = md.fmiVersion.startswith("3")
    fmu = (FMU3Slave if v3 else FMU2Slave)(guid=md.guid, unzipDirectory=folder,
                                          modelIdentifier=md.coSimulation.modelIdentifier,
                                          instanceName="long")
    fmu.instantiate()
    vr = {v.name: v.valueReference for v in md.modelVariables}
    set_, get = (fmu.setFloat64, fmu.getFloat64) if v3 else (fmu.setReal, fmu.getReal)
    if v3:
        fmu.enterInitializationMode(startTime=0.0)
    else:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    fmu.setString([vr["pad"]], ["medium"])
    for name, value in start.items():
        set_([vr[name]], [value])
    fmu.exitInitializationMode()
    return fmu, vr, set_, get


LONG_STEPS = (1e10, 1e100, 1e200, 1.7e308)


def _long_step(fmu_folders, kind, force, h, **start):
    """``doStep(0, h)`` of a fresh instance with ``contact_force`` held at ``force`` (N);
    returns the rail displacement and velocity after it (a status above warning fails)."""
    from fmpy.fmi1 import FMICallException
    fmu, vr, set_, get = _slave(fmu_folders, kind, **start)
    try:
        set_([vr["contact_force"]], [force])
        fmu.doStep(0.0, h)  # raises on any status above warning
        return get([vr["rail_displacement"], vr["rail_velocity"]])
    except FMICallException as exc:
        pytest.fail(f"h = {h:g}: {exc}")
    finally:
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_2_a_long_step_reaches_the_static_state_of_the_held_force(fmu_folders, params, kind):
    """``doStep(0, h)`` with a held force of 120 kN (static load 100 kN) for h up to the
    largest double: the exact state is the static one of the linear model,
    ``w = w0 - C A^-1 B dF``, at rest. Before: Fatal (OverflowError) for the PythonFMU
    at 1e100; the native FMUs returned the 100 kN state with 0.0059 m/s at 1e200 (a
    complex division that overflowed) and NaN at 1.7e308."""
    from railtrack.statespace.fits import load_fit
    doc = load_fit(params, "medium")
    A, B, C = (np.asarray(doc[k], dtype=float) for k in ("A", "B", "C"))
    dF = 20e3
    # reference: the static solution A x = -B dF, by a dense solve (not the modal stepping)
    w_ref = doc["static_deflection"] + float((C.reshape(1, -1) @ np.linalg.solve(
        A, -B.reshape(-1, 1) * dF))[0, 0])
    for h in LONG_STEPS:
        w, v = _long_step(fmu_folders, kind, doc["static_load"] + dF, h)
        # measured: 0 to 3e-16 relative, |v| <= 1e-20 m/s
        assert abs(w - w_ref) <= 1e-12 * abs(w_ref - doc["static_deflection"]), (h, w, w_ref)
        assert abs(v) <= 1e-12, (h, v)


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_2_a_long_step_with_force_rates_is_refused_with_the_reason(fmu_folders, params, kind):
    """A force ramp over 1e200 s has no finite end: the step is refused (discard), the
    state is kept (a short step after it is the same as without it), never NaN or OK."""
    from fmpy.fmi1 import FMICallException
    fmu, vr, set_, get = _slave(fmu_folders, kind)
    try:
        set_([vr["contact_force"], vr["contact_force_rate"]], [110e3, 1e3])
        with pytest.raises(FMICallException, match="(?i)discard"):
            fmu.doStep(0.0, 1e200)
        set_([vr["contact_force_rate"]], [0.0])
        fmu.doStep(0.0, 1e-3)
        after = get([vr["rail_displacement"]])[0]
    finally:
        fmu.terminate()
        fmu.freeInstance()
    fmu, vr, set_, get = _slave(fmu_folders, kind)
    try:
        set_([vr["contact_force"]], [110e3])
        fmu.doStep(0.0, 1e-3)
        assert get([vr["rail_displacement"]])[0] == after
    finally:
        fmu.terminate()
        fmu.freeInstance()


# --- 2: close twice ------------------------------------------------------------------------

_CLOSE_TWICE = """
import sys
from railtrack.timedomain.cosim import TrackFMU
t = TrackFMU(sys.argv[1], "medium")
t.step(0.0, 1e-4, 1.1e5)
t.checkpoint()
t.close()
t.close()
print("closed twice")
"""


@pytest.mark.parametrize("kind", ["python", "native"])
def test_2_closing_a_track_fmu_twice_is_harmless(fmu_folders, tmp_path, kind):
    """``TrackFMU.close()`` twice aborted the process ("double free", PythonFMU) or
    segfaulted (native): run in a child process, which must exit 0."""
    from railtrack.fmu.build import build_fmus
    path = build_fmus(tmp_path, kinds=(kind,))[kind]
    res = subprocess.run([sys.executable, "-c", _CLOSE_TWICE, str(path)], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == "closed twice", res.stderr[-2000:]


# --- 2: the size guard counts wheels² --------------------------------------------------

@pytest.mark.parametrize("command", ["receptance", "frf"])
def test_2_sixteen_wheels_are_refused_with_the_estimate_before_the_work(capsys, monkeypatch,
                                                                        command):
    """16 wheels at --n 100000 ran past 5 minutes at 7.3 GB: n N² is bounded, and the
    refusal (with the estimate) comes before any solve."""
    import railtrack.frequency.bogie
    import railtrack.frequency.multiwheel

    def ran(*a, **k):
        raise AssertionError("the computation started before the refusal")
    monkeypatch.setattr(railtrack.frequency.multiwheel, "bogie_receptance", ran)
    monkeypatch.setattr(railtrack.frequency.bogie, "bogie_frfs", ran)
    err = fails(capsys, [command, "--pad", "medium", "--fmin", "1", "--fmax", "1000", "--n",
                         "100000", "--wheels", "16", "--spacing", "2.5", "--json"],
                "--n 100000 with 16 wheels", "2.56e+07", "GB of memory", "--n <= 390")
    # 16 wheels: 390 frequencies still run (N = 1 keeps its 100 000)
    monkeypatch.undo()
    assert main([command, "--pad", "medium", "--fmin", "1", "--fmax", "1000", "--n", "390",
                 "--wheels", "16", "--spacing", "2.5", "--json"]) == 0
    assert len(json.loads(capsys.readouterr().out)["f"]) == 390


# --- 2: Ctrl-C ---------------------------------------------------------------------------

def test_2_the_command_line_imports_no_layer_before_main():
    """A Ctrl-C in a command's first ~2 s gave a KeyboardInterrupt traceback from the
    imports: ``import railtrack.cli`` imported scipy and every layer (1.6 s) before main()
    could catch anything. Now the package's API loads on first use."""
    code = ("import sys, railtrack.cli; print(sorted(m for m in ('scipy', 'railtrack.track', "
            "'railtrack.frequency', 'railtrack.statespace') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert res.stdout.strip() == "[]", res.stdout + res.stderr
    res = subprocess.run([sys.executable, "-c", "import railtrack; print(railtrack."
                          "rail_receptance.__module__, 'PAD_NAMES' in dir(railtrack))"],
                         cwd=REPO, capture_output=True, text=True, timeout=120)
    assert res.stdout.split() == ["railtrack.frequency.receptance", "True"], res.stderr


_SIGINT_RUN = """
import sys
import railtrack.cli
print("imported", flush=True)
sys.exit(railtrack.cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("kind", ["python", "native"])
def test_2_ctrl_c_during_simulate_is_a_clean_interrupt(tmp_path, kind):
    """SIGINT at several moments of a run through the FMU: exit 130, 'railtrack:
    interrupted' as the last line, no traceback, no false 'refused the step' or 'could not
    restore its state', no segfault, nothing written. Before: 3 segfaults and 3 false FMU
    errors in 8 tries with the PythonFMU."""
    import signal
    from railtrack.fmu.build import build_fmus
    fmu = build_fmus(tmp_path / "fmu", kinds=(kind,))[kind]
    # 600 s simulated: the compiled master steps the native FMU at ~1 us a step, so the run
    # must outlast the last signal (200 s ended before 3 s, and a SIGINT at interpreter exit
    # is no test of the loop)
    for k, delay in enumerate((0.2, 0.6, 1.2, 2.0, 3.0)):
        out = tmp_path / f"run{k}.csv"
        proc = subprocess.Popen(
            [sys.executable, "-c", _SIGINT_RUN, "simulate", "--pad", "medium", "--roughness",
             "harmonic", "--frequency", "100", "--duration", "600", "--step", "1e-4",
             "--output-interval", "0.01", "--fmu", str(fmu), "--out", str(out), "--json"],
            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "imported"
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
        stdout, err = proc.communicate(timeout=120)
        assert proc.returncode == 130, (delay, proc.returncode, err[-3000:])
        assert err.strip().splitlines()[-1] == "railtrack: interrupted", (delay, err[-3000:])
        assert "Traceback" not in err and "refused" not in err and "restore" not in err, err
        assert stdout == "" and not out.exists() and not out.with_suffix(".json").exists()
        assert not list(tmp_path.glob(".*")), list(tmp_path.glob(".*"))  # no temporaries


# --- 3: build-fmu --out never replaces a user's file ---------------------------------------

@pytest.mark.parametrize("name, content", [
    ("RailTrack.fmu", None),  # a foreign FMU (a zip of another model)
    ("RailTrackNative.fmu", b"my notes\n"),
    ("RailTrackNative3.fmu", b"PK not really a zip"),
])
@pytest.mark.parametrize("wheels", [[], ["--wheels", "2", "--spacing", "2.5"]])
def test_3_build_fmu_refuses_to_replace_a_foreign_file(tmp_path, capsys, monkeypatch, name,
                                                       content, wheels):
    """build-fmu --out DIR silently replaced a foreign RailTrack.fmu and a user's text
    file named RailTrackNative.fmu; now refused before anything is built."""
    import zipfile
    import railtrack.fmu.build
    import railtrack.fmu.native

    def ran(*a, **k):
        raise AssertionError("the build started before the refusal")
    monkeypatch.setattr(railtrack.fmu.build, "build_fmu", ran)
    monkeypatch.setattr(railtrack.fmu.native, "build_native", ran)
    target = tmp_path / name
    if content is None:
        with zipfile.ZipFile(target, "w") as z:
            z.writestr("modelDescription.xml", '<fmiModelDescription modelName="Other" '
                       'fmiVersion="2.0"><CoSimulation modelIdentifier="Other"/>'
                       '</fmiModelDescription>')
    else:
        target.write_bytes(content)
    before = target.read_bytes()
    fails(capsys, ["build-fmu", "--out", str(tmp_path)] + wheels, str(target),
          "exists and is not an FMU written by railtrack")
    assert target.read_bytes() == before


@pytest.mark.parametrize("name", ["RailTrackBay.fmu", "RailTrackBayNative.fmu",
                                  "RailTrackBayNative3.fmu", "RailTrack.fmu"])
def test_3_discrete_build_refuses_to_replace_a_foreign_file(tmp_path, capsys, monkeypatch,
                                                           name):
    """build-fmu --support discrete: a user's file under a bay FMU's name (or a continuous
    FMU where a bay FMU goes) is refused before anything is built, and left as it was."""
    import railtrack.fmu.bay

    def ran(*a, **k):
        raise AssertionError("the build started before the refusal")
    monkeypatch.setattr(railtrack.fmu.bay, "build_bay_fmus", ran)
    target = tmp_path / name
    target.write_text("my notes\n")
    names = {"RailTrack.fmu"}
    if name in names:  # not a bay name: a discrete build leaves it alone
        monkeypatch.setattr(railtrack.fmu.bay, "build_bay_fmus", lambda *a, **k: {})
        assert main(["build-fmu", "--support", "discrete", "--out", str(tmp_path)]) == 0
    else:
        fails(capsys, ["build-fmu", "--support", "discrete", "--out", str(tmp_path)],
              str(target), "exists and is not an FMU written by railtrack")
    assert target.read_text() == "my notes\n"


def test_3_build_fmu_script_refuses_too(tmp_path):
    target = tmp_path / "RailTrackNative.fmu"
    target.write_text("my notes\n")
    res = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--out", str(tmp_path)],
                         cwd=REPO, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "exists and is not an FMU" in res.stderr, res.stderr
    assert target.read_text() == "my notes\n"
    assert not (tmp_path / "RailTrack.fmu").exists()


def test_3_build_fmu_replaces_its_own_fmus(tmp_path, capsys):
    assert main(["build-fmu", "--out", str(tmp_path), "--json"]) == 0
    first = {k: Path(v).stat().st_mtime_ns for k, v in json.loads(capsys.readouterr().out).items()}
    assert main(["build-fmu", "--out", str(tmp_path), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert set(again) == set(first) == {"python", "native", "native3"}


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


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_2_a_long_load_scheduled_step_reaches_the_static_curve(fmu_folders, capsys, kind):
    """The same with load_filter_frequency = 5 Hz (load-scheduled): the filter reaches the
    held 120 kN and the models come to rest, so the rail sits on the static curve there
    (the equilibrium's w0, an independent nonlinear solve). Before: NaN with status OK
    through the PythonFMU (the matrix exponential overflowed)."""
    eq, _ = _json_and_err(capsys, ["equilibrium", "--pad", "medium", "--load", "120e3",
                                   "--json"])
    for h in LONG_STEPS:
        w, v = _long_step(fmu_folders, kind, 120e3, h, load_filter_frequency=5.0)
        # measured 2.3e-10 relative (the FMUs' static curve, a Hermite interpolant of the
        # load grid, against the nonlinear equilibrium), |v| <= 3e-16 m/s
        assert w == pytest.approx(eq["w0"], rel=2e-9), (h, w)
        assert abs(v) <= 1e-12, (h, v)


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
