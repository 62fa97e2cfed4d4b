"""RailTrack.fmu (the PythonFMU slave) in the hosts the native FMUs pass: a C host with
libpython preloaded (clean exits, valgrind), fmpy's CLI and API with and without an input
file, libcosim; memory over instantiate/free cycles, a discard outside the initialised
state, going on after the documented fmi2Fatal; ``DefaultExperiment`` and
``documentation/index.html``. Each host's numbers are checked against the native FMU in
the same host (an independent implementation of the same fits, in C).

The defects these tests pin (issue 21), and where the cause is:

- D1, SIGABRT at process exit: PythonFMU 0.7 releases its interpreter state twice on
  Linux (static destructor, then unload hook); the slave releases it once before
  (``_release_at_exit``).
- D2, a percent-encoded resource URI: PythonFMU 0.7 decodes only ``%20``, does not find
  its own files and calls a NULL class (segfault) before any code of the slave runs:
  recorded as an expected failure; the native FMU is the choice there (README).
- D3, memory per instantiate/free: PythonFMU re-executes its entry script per instance
  and keeps what it defined (``fmu_src/railtrack_fmu_entry.py``).
- D4, ``fmi2DoStep`` outside the initialised state: refused (discard), as the native FMUs.
- D5, a crash after ``fmi2FreeInstance`` following the fmi2Fatal: PythonFMU drops its
  references twice (``_keep_alive``).
"""
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu

from railtrack.fmu.build import build_fmus
from railtrack.statespace.fits import load_fit
from railtrack.fmu.native import STEP_SIZE, STOP_TIME
from railtrack.fmu.pyexport import EXCEPTION_STATUS, export_choice

from fmu_driver import DRIVER, MEMORY_PER_CYCLE, host, run_python  # noqa: F401 (a fixture)

PYTHON_SITE = str(Path(np.__file__).resolve().parent.parent)  # numpy for the embedded Python


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("hosts"), kinds=("python", "native"))


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    return {k: (read_model_description(str(p)), Path(extract(str(p), str(
        tmp_path_factory.mktemp(f"x_{k}"))))) for k, p in fmus.items()}


# ---- D3: memory over instantiate/free cycles -------------------------------------------

@pytest.mark.parametrize("kind", ["python", "native"])
def test_memory_flat_over_300_instantiate_free_cycles(fmus, kind):
    """Resident size over 300 instantiate/initialise/10 steps/terminate/free cycles after
    20 to warm up: <= 10 kB per cycle (issue 21). Measured: PythonFMU slave 2.3-2.7
    kB/cycle (131 kB before the entry script, 19.5 kB while every instance parsed its
    fits), native 1.7-1.9 kB (fmpy's own share); a minimal PythonFMU slave 6.9 kB."""
    res = run_python(DRIVER.format(path=str(fmus[kind])) + MEMORY_PER_CYCLE)
    assert res.returncode == 0, res.stderr[-2000:]
    per_cycle = float(res.stdout.split()[-1])
    assert per_cycle <= 10e3, f"{kind}: {per_cycle / 1e3:.1f} kB per instantiate/free cycle"


# ---- D4: fmi2DoStep outside the initialised state ---------------------------------------

@pytest.mark.parametrize("kind", ["python", "native"])
def test_do_step_outside_the_initialised_state_is_discarded(unzipped, kind, capfd):
    """Before exitInitializationMode, after fmi2Terminate and after fmi2Reset: fmi2Discard
    with the reason logged, and the state untouched (the step in between is the same as a
    fresh instance's)."""
    from fmpy.fmi2 import FMU2Slave
    md, folder = unzipped[kind]

    def make(name):
        f = FMU2Slave(guid=md.guid, unzipDirectory=str(folder),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        f.instantiate(loggingOn=True)
        f.setupExperiment(startTime=0.0)
        return f

    def refused(call):
        with pytest.raises(Exception, match="status 2"):
            call()

    ref = make("ref")
    ref.enterInitializationMode()
    ref.exitInitializationMode()
    ref.setReal([0], [1.2e5])
    ref.doStep(0.0, 1e-4)
    w_ref = ref.getReal([1])[0]
    ref.terminate()
    ref.freeInstance()

    f = make("outside")
    f.setReal([0], [1.2e5])
    refused(lambda: f.doStep(0.0, 1e-4))              # instantiated
    f.enterInitializationMode()
    refused(lambda: f.doStep(0.0, 1e-4))              # initialisation mode
    f.exitInitializationMode()
    f.doStep(0.0, 1e-4)                               # running: the same step as ref's
    assert f.getReal([1])[0] == w_ref
    f.terminate()
    refused(lambda: f.doStep(1e-4, 1e-4))             # terminated
    f.reset()
    refused(lambda: f.doStep(0.0, 1e-4))              # reset: instantiated again
    f.freeInstance()
    log = "".join(capfd.readouterr())
    assert log.count("doStep refused: the FMU is not initialised") >= 3
    if kind == "python":
        assert "doStep refused: the FMU is terminated" in log


# ---- D5: going on after the fmi2Fatal from exit-initialisation -------------------------

def test_free_after_the_fatal_and_go_on(fmus):
    """20 rounds of: an instance with static_load out of range (fmi2Fatal from
    exitInitializationMode with PythonFMU, fmi2Error with railtrack's export layer,
    documented), fmi2FreeInstance, a garbage collection, then a
    valid instance that runs 10 steps: every valid run gives the displacement of a run
    before any fatal, bit for bit, and the process exits cleanly. Before: a segfault within
    2-20 rounds (PythonFMU dropped its references to the failed instance twice)."""
    code = DRIVER.format(path=str(fmus["python"])) + f"""
RAISED = "status {EXCEPTION_STATUS[export_choice()]}"
""" + """
w0 = run(instance("first"))
same = 0
for k in range(20):
    bad = instance(f"bad{k}", static_load=1.0)
    try:
        bad.exitInitializationMode()
    except Exception as exc:
        assert RAISED in str(exc), exc
    else:
        raise SystemExit("exitInitializationMode accepted static_load = 1 N")
    bad.freeInstance()
    gc.collect()
    same += run(instance(f"good{k}")) == w0
print(same, w0)
"""
    res = run_python(code)
    assert res.returncode == 0, f"status {res.returncode}: {res.stderr[-2000:]}"
    same, w0 = res.stdout.splitlines()[-1].split()  # before it: fmpy prints the FMU's log
    assert same == "20" and float(w0) > 0


def test_unknown_references_of_every_type_are_refused_not_fatal(fmus, params):
    """getInteger/getBoolean/getString/setInteger/setBoolean with an unknown or wrongly
    typed value reference: refused and logged (fmi2OK, PythonFMU has no error status; the
    native FMUs say fmi2Error), the defaults read back, the valid fit_order still read,
    (the order of the fit document at the parameter set's load), and the instance then
    steps as a fresh one, bit for bit; 5 rounds with fmi2FreeInstance, clean exit.
    Before: fmi2Fatal, and the Python exception leaked into the host's ctypes call
    (SystemError)."""
    code = DRIVER.format(path=str(fmus["python"])) + """
w0 = run(instance("first"))
for k in range(5):
    f = instance(f"misuse{k}")
    f.exitInitializationMode()
    got = [f.getInteger([999]), f.getBoolean([0]), f.getString([999]),
           f.setInteger([8], [3]), f.setBoolean([999], [True]), f.getInteger([8])]
    f.setReal([0], [1.1e5])
    t = 0.0
    for i in range(10):
        f.setReal([0], [1.1e5])
        f.doStep(t, 1e-4)
        t += 1e-4
    same = f.getReal([1])[0] == w0
    f.terminate()
    f.freeInstance()
    gc.collect()
print(got, same)
"""
    res = run_python(code)
    assert res.returncode == 0, f"status {res.returncode}: {res.stderr[-2000:]}"
    order = len(load_fit(params, "medium")["A"])  # at the set's load: today's fit
    assert res.stdout.split("\n")[-2] == f"[[0], [0], [b''], None, None, [{order}]] True"


# ---- D1: the C host with libpython preloaded --------------------------------------------

def libpython():
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("LDLIBRARY") or "")
    return lib if lib.suffix == ".so" and lib.is_file() else None


needs_libpython = pytest.mark.skipif(libpython() is None,
                                     reason="no shared libpython to preload")


def run_c_host(host, unzipped, kind, *args, tool=(), timeout=600, extra_env=None):
    md, folder = unzipped[kind]
    ident = md.coSimulation.modelIdentifier
    env = {}
    if kind == "python":  # PythonFMU's README: a non-Python host preloads libpython
        env = {"LD_PRELOAD": str(libpython()), "PYTHONHOME": sys.base_prefix,
               "PYTHONPATH": PYTHON_SITE, "PYTHONDONTWRITEBYTECODE": "1",
               "FMU_RESOURCES": (folder / "resources").as_uri(), **(extra_env or {})}
    return subprocess.run([*tool, str(host), "2", str(folder / "binaries" / "linux64" /
                                                      f"{ident}.so"), md.guid, "medium",
                           *map(str, args)], env=env, capture_output=True, text=True,
                          timeout=timeout)


@needs_libpython
def test_c_host_20_of_20_clean_exits(host, unzipped):  # noqa: F811
    """20 processes of 20 instantiate/step/free cycles each, no __pycache__ (the issue's
    trigger): every one exits with status 0. Before: 5 of 5 aborted at exit ("free():
    corrupted unsorted chunks")."""
    bad = []
    for k in range(20):
        res = run_c_host(host, unzipped, "python", "cycles", 20)
        if res.returncode != 0 or res.stdout.strip() != "20 cycles":
            bad.append(f"run {k}: status {res.returncode}, {res.stderr[-300:]!r}")
    assert not bad, f"{len(bad)} of 20 runs failed: {bad[:3]}"


@needs_libpython
def test_c_host_runs_agree_with_the_native_fmu(host, unzipped, tmp_path):  # noqa: F811
    """400 steps of 1e-4 s under a random force history in the C host: the PythonFMU slave
    against the native FMU in the same host, relative to the range of the displacement
    (measured 1.6e-15)."""
    rng = np.random.default_rng(21)
    force = 1e5 + np.cumsum(rng.normal(0.0, 500.0, 400))
    steps = tmp_path / "steps.txt"
    steps.write_text("".join(f"1e-4 {float(F)!r}\n" for F in force))
    out = {}
    for kind in ("python", "native"):
        res = run_c_host(host, unzipped, kind, "run", steps, tmp_path / f"{kind}.txt")
        assert res.returncode == 0, f"{kind}: {res.stderr[-1000:]}"
        out[kind] = np.loadtxt(tmp_path / f"{kind}.txt")
    err = np.max(np.abs(out["python"] - out["native"])) / np.ptp(out["native"])
    assert err <= 8e-15, f"PythonFMU vs native FMU in the C host: {err:.2e}"


@needs_libpython
@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
def test_c_host_under_valgrind_no_invalid_access(host, unzipped):  # noqa: F811
    """3 cycles under valgrind: no invalid read, write or free, apart from the dynamic
    loader's strncmp over-read (a known false positive, also without any FMU) and
    CPython's own uninitialised-value reports (no suppression file here). Before: an
    invalid read of the freed interpreter state in PythonFMU's
    finalizePythonInterpreter."""
    res = run_c_host(host, unzipped, "python", "cycles", 3,
                     tool=["valgrind", "--error-limit=no", "--num-callers=30"],
                     extra_env={"PYTHONMALLOC": "malloc"})  # valgrind sees every block
    assert res.returncode == 0, res.stderr[-3000:]
    blocks = re.split(r"\n==\d+==\s*\n", res.stderr)  # one error report each
    invalid = [b for b in blocks if re.search(r"Invalid (read|write|free)|Mismatched free", b)
               and "strncmp (strcmp-sse2.S" not in b]
    assert not invalid, "\n".join(invalid[:2])
    assert "finalizePythonInterpreter" not in res.stderr


# ---- fmpy: CLI and API, with and without an input file ---------------------------------

def fmpy_cli(path, *args):
    return subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(path), *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("with_input", [False, True])
def test_fmpy_cli_exits_cleanly_and_agrees_with_the_native_fmu(fmus, tmp_path, with_input):
    """``fmpy simulate`` over the DefaultExperiment (0.1 s, 1e-4 s steps), 5 processes: all
    exit with status 0; the result equals the native FMU's under the same CLI (a 10 kN step
    of contact_force at 10 ms from the input file; without one, rest at the static load).
    Measured: 0 at rest (bound 1e-14 of the static deflection), 2.5e-15 of the dynamic
    response."""
    args = []
    if with_input:
        (tmp_path / "in.csv").write_text('"time","contact_force"\n0,100000\n0.01,100000\n'
                                         "0.01,110000\n0.1,110000\n")
        args = ["--input-file", tmp_path / "in.csv"]
    out = {}
    for kind in ("native", "python"):
        for k in range(5 if kind == "python" else 1):
            csv = tmp_path / f"{kind}{k}.csv"
            res = fmpy_cli(fmus[kind], *args, "--output-file", csv)
            assert res.returncode == 0, f"{kind} run {k}: {res.returncode} {res.stderr[-500:]}"
        out[kind] = np.genfromtxt(csv, delimiter=",", names=True)
    n, p = out["native"], out["python"]
    assert n.size == p.size == round(STOP_TIME / STEP_SIZE) + 1
    w0 = n["rail_displacement"][0]
    dyn = n["rail_displacement"] - w0
    scale = np.max(np.abs(dyn)) if with_input else w0
    err = np.max(np.abs(p["rail_displacement"] - n["rail_displacement"])) / scale
    assert err <= 1e-14, f"PythonFMU vs native FMU in fmpy's CLI: {err:.2e}"
    if with_input:
        assert dyn[-1] > 0.5 * np.max(dyn)  # pushed down by the extra 10 kN


@pytest.mark.parametrize("with_input", [False, True])
def test_fmpy_api_agrees_with_the_native_fmu(fmus, with_input):
    """``fmpy.simulate_fmu`` with and without an input table: the same as the native FMU
    (measured: 0 at rest, 2.5e-15 of the dynamic response; bound 1e-14)."""
    kw = dict(start_values={"pad": "soft"}, output=["rail_displacement"], stop_time=0.02)
    if with_input:
        kw["input"] = np.array([(0.0, 1e5), (0.005, 1e5), (0.005, 1.2e5), (0.02, 1.2e5)],
                               dtype=[("time", float), ("contact_force", float)])
    res = {k: simulate_fmu(str(fmus[k]), **kw)["rail_displacement"] for k in fmus}
    n, p = res["native"], res["python"]
    scale = np.max(np.abs(n - n[0])) if with_input else n[0]
    err = np.max(np.abs(p - n)) / scale
    assert n.size == p.size and err <= 1e-14, f"PythonFMU vs native FMU, fmpy API: {err:.2e}"


# ---- libcosim ------------------------------------------------------------------------------

def test_libcosim_runs_the_pythonfmu_slave(fmus):
    """libcosim (libcosimpy, a C++ host calling from its own worker thread): a force step
    held for 100 steps of 1e-4 s, the PythonFMU slave against the native FMU in libcosim
    (measured 1.5e-16 of the displacement, 4.5e-14 of the velocity)."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is in the [test] extra")
    code = f"""
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
for path in ({str(fmus['python'])!r}, {str(fmus['native'])!r}):
    ex = CosimExecution.from_step_size(step_size=100_000)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="t"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    assert ex.real_initial_value(slave_index=idx, variable_reference=0, value=1.1e5)
    assert ex.step(step_count=100)
    print(*obs.last_real_values(slave_index=idx, variable_references=[1, 2]))
"""
    res = run_python(code)
    assert res.returncode == 0, res.stderr[-2000:]
    # libcosim logs on stdout too: the two result lines are the ones of two numbers
    lines = [ln.split() for ln in res.stdout.splitlines()
             if re.fullmatch(r"\S+ \S+", ln) and not ln.startswith("[")]
    (wp, vp), (wn, vn) = [map(float, ln) for ln in lines]
    assert abs(wp - wn) <= 1e-14 * wn and abs(vp - vn) <= 2e-13 * abs(vn), (wp, wn, vp, vn)


# ---- D2: an extraction path that the resource URI percent-encodes -----------------------

INSTANTIATE_IN = """
import sys
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
folder = sys.argv[1]
md = read_model_description(folder + "/modelDescription.xml")
f = FMU2Slave(guid=md.guid, unzipDirectory=folder,
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="odd")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode()
f.exitInitializationMode()
f.setReal([0], [1.1e5])
f.doStep(0.0, 1e-4)
print(f.getReal([1])[0])
f.terminate()
f.freeInstance()
"""


def run_in_folder(fmu, folder):
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    return subprocess.run([sys.executable, "-c", INSTANTIATE_IN, str(folder)],
                          capture_output=True, text=True, timeout=120)


def test_an_extraction_path_with_spaces_works(fmus, tmp_path):
    """PythonFMU decodes %20: a folder with spaces works, and steps as the native FMU
    (measured: equal; bound 1e-15)."""
    w = {}
    for kind in ("python", "native"):
        res = run_in_folder(fmus[kind], tmp_path / f"with spaces {kind}")
        assert res.returncode == 0, res.stderr[-1000:]
        w[kind] = float(res.stdout.split()[-1])
    assert abs(w["python"] - w["native"]) <= 1e-15 * w["native"], w


@pytest.mark.xfail(export_choice() == "pythonfmu", strict=True,
                   reason="PythonFMU 0.7's fmi2Instantiate decodes only %20 in "
                   "the resource URI: it cannot find its own files and calls a NULL class "
                   "(segfault) before any code of the slave runs; pythonfmu 0.6.3 fails "
                   "cleanly, 0.6.5-0.7.0 segfault (0.6.0-0.6.2 need libpython 3.8/3.9, "
                   "0.6.4 ships no Linux binary). Use RailTrackNative.fmu there (README)")
def test_an_extraction_path_with_non_ascii_and_hash_percent_ampersand(fmus, tmp_path):
    res = run_in_folder(fmus["python"], tmp_path / "Jos\u00e9 #%& x")
    assert res.returncode == 0, f"status {res.returncode}: {res.stderr[-500:]}"


def test_the_native_fmu_takes_that_path(fmus, tmp_path):
    """The choice where D2 bites: the native FMU in the same folder name."""
    res = run_in_folder(fmus["native"], tmp_path / "Jos\u00e9 #%& x")
    assert res.returncode == 0 and float(res.stdout.split()[-1]) > 0, res.stderr[-500:]


# ---- item 3: DefaultExperiment and documentation ----------------------------------------

def test_default_experiment_and_documentation(fmus, unzipped):
    """The PythonFMU's DefaultExperiment is the native FMU's (with stepSize); its
    documentation/index.html lists every variable of its model description with its value
    reference and causality, and names the native FMU for the hosts where it is the
    choice."""
    md = {k: unzipped[k][0] for k in fmus}
    de = {k: (m.defaultExperiment.startTime, m.defaultExperiment.stopTime,
              m.defaultExperiment.stepSize) for k, m in md.items()}
    assert de["python"] == de["native"] and float(de["python"][2]) == STEP_SIZE
    html = (unzipped["python"][1] / "documentation" / "index.html").read_text()
    rows = re.findall(r"<tr><td>(\d+)</td><td>([^<]+)</td><td>(\w+)</td>", html)
    assert [(int(vr), n, c) for vr, n, c in rows] == [
        (v.valueReference, v.name, v.causality) for v in md["python"].modelVariables]
    assert "PythonFMU" in html and "RailTrackNative.fmu" in html
    assert "libpython" in html
    res = subprocess.run([sys.executable, "-m", "fmpy", "validate", str(fmus["python"])],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "No problems found" in res.stdout, res.stdout + res.stderr

