"""Failure behaviour, round three (issue 24), items 1-3: the FMU cache, long steps, close,
sizes, Ctrl-C, build-fmu --out; each test reproduces one defect first (items 4-8:
``test_failures_24_outputs.py``).

Item numbers of the issue are in the test names. Refusals go through the command line:
exit status 2, one line ``railtrack: error: ...``, no traceback.
"""
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from railtrack.cli import main
from railtrack.track.parameters import DEFAULT_PARAMS, load_parameters
from test_failures import fails  # exit 2, one line 'railtrack: error: ...', no traceback
from test_failures_24_outputs import _json_and_err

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
    fails(capsys, [command, "--pad", "medium", "--fmin", "1", "--fmax", "1000", "--n",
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


def _import_failed_by_ctrl_c():
    """What Ctrl-C inside a C extension's import raises: an ImportError a few links down
    the chain from the KeyboardInterrupt (seen once under load, during the parser's
    imports)."""
    try:
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as ki:
            raise ImportError("numpy.core.multiarray failed to import") from ki
    except ImportError:
        raise ImportError("initialization failed")


@pytest.mark.parametrize("where", ["parser", "command"])
def test_2_ctrl_c_in_an_extensions_import_is_an_interrupt(capsys, monkeypatch, where):
    """An import that Ctrl-C broke, in the parser's imports or in a command's lazy ones:
    exit 130, 'railtrack: interrupted', no traceback (before: exit 1 and a traceback when
    the ImportError was not the KeyboardInterrupt's direct successor, or came from the
    parser). Any other ImportError still propagates."""
    import railtrack.cli as cli
    if where == "parser":
        monkeypatch.setattr(cli, "build_parser", lambda: _import_failed_by_ctrl_c())
    else:
        monkeypatch.setattr(cli, "_check_extras", lambda args: _import_failed_by_ctrl_c())
    assert cli.main(["equilibrium", "--pad", "medium"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "railtrack: interrupted"
    monkeypatch.setattr(cli, "build_parser", lambda: (_ for _ in ()).throw(
        ImportError("no such module")))
    with pytest.raises(ImportError, match="no such module"):
        cli.main(["equilibrium"])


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


def test_2_a_ctrl_c_a_library_swallowed_still_ends_the_command(tmp_path, capsys, monkeypatch,
                                                              request):
    """SIGINT whose KeyboardInterrupt a library drops (scipy treats an ImportError from a
    C extension's interrupted import as 'optional part missing': a SIGINT 0.2 s into a
    loaded simulate was lost and the run went to its end): noted by the command's handler,
    it ends the command at the next point that honours it, before anything is written;
    exit 130, 'railtrack: interrupted'. Here the parser's build swallows one, and in a
    second run the command's work does before its FMU loop starts."""
    import signal

    import railtrack.cli as cli
    from railtrack.cli import parser as parser_module
    # Python's own handler, whatever the suite inherited (a run started in the background
    # of a non-interactive shell ignores SIGINT); the inherited one back afterwards
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    request.addfinalizer(lambda: signal.signal(signal.SIGINT, inherited))

    def swallowed():
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass  # what the library did

    real = parser_module.build_parser

    def build():
        swallowed()
        return real()
    monkeypatch.setattr(cli, "build_parser", build)
    assert cli.main(["equilibrium", "--pad", "medium"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "railtrack: interrupted"
    monkeypatch.setattr(cli, "build_parser", real)
    import railtrack.cli.timedomain as td
    real_rough = td.roughness_of

    def rough(*a, **k):
        swallowed()
        return real_rough(*a, **k)
    monkeypatch.setattr(td, "roughness_of", rough)
    out = tmp_path / "run.csv"
    assert cli.main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency",
                     "100", "--duration", "0.01", "--out", str(out), "--fmu", "native"]) == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == "railtrack: interrupted"
    assert not out.exists() and not out.with_suffix(".json").exists()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # put back
