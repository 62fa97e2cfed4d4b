"""railtrack's own FMI 2.0 export layer behind RailTrack.fmu (``fmu_src/pyexport/``, C,
``build_fmu(export="railtrack")``): the same slave driven through the same Python protocol as
PythonFMU's library, checked against that build (bit for bit) and against the native FMU
(an independent C implementation of the same fits) in the same host.

What it fixes that PythonFMU 0.7 cannot (issue 21, D2): an extraction path with a non-ASCII
character, a space, ``#``, ``%`` and ``&`` (the resource URI percent-encodes them), in fmpy
and in a C host. The host matrix of ``tests/test_pythonfmu_hosts.py`` runs against this
layer too with ``RAILTRACK_FMU_EXPORT=railtrack``.
"""
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from railtrack.fmu.build import build_fmu, build_fmus
from railtrack.fmu.pyexport import build_export_library

from fmu_driver import DRIVER, MEMORY_PER_CYCLE, host, run_python  # noqa: F401 (a fixture)
from test_pythonfmu_hosts import PYTHON_SITE, libpython, needs_libpython, run_in_folder

ODD = "Jos\u00e9 #%& x"  # the resource URI escapes every one of these characters


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    base = tmp_path_factory.mktemp("pyexport")
    return {"railtrack": build_fmu(base / "rt", export="railtrack"),
            "pythonfmu": build_fmu(base / "pf", export="pythonfmu"),
            "native": build_fmus(base / "nat", kinds=("native",))["native"]}


@pytest.fixture(scope="module")
def odd_folders(fmus, tmp_path_factory):
    """Each FMU extracted into a folder named ``ODD`` (one parent per FMU kind)."""
    out = {}
    for kind, path in fmus.items():
        folder = tmp_path_factory.mktemp(f"odd_{kind}") / ODD
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
        out[kind] = folder
    return out


def test_same_archive_apart_from_the_linux_binary(fmus):
    """The layer replaces only ``binaries/linux64/RailTrack.so``: the same files, the same
    resources byte for byte, the same model variables (names, value references,
    causalities, start values, units, limits) as the PythonFMU build; the documentation
    says which layer runs where."""
    zr, zp = zipfile.ZipFile(fmus["railtrack"]), zipfile.ZipFile(fmus["pythonfmu"])
    assert sorted(zr.namelist()) == sorted(zp.namelist())
    binary, doc = "binaries/linux64/RailTrack.so", "documentation/index.html"
    differ = [n for n in zr.namelist() if n not in (binary, doc, "modelDescription.xml")
              and zr.read(n) != zp.read(n)]
    assert not differ and zr.read(binary) != zp.read(binary)
    assert "Linux: railtrack's export layer" in zr.read(doc).decode()
    assert "railtrack's export layer" not in zp.read(doc).decode()

    def variables(z):
        root = ET.fromstring(z.read("modelDescription.xml"))
        return [ET.tostring(v) for v in root.find("ModelVariables")]
    assert variables(zr) == variables(zp)


def test_odd_extraction_path_through_fmpy(fmus, tmp_path):
    """D2 fixed: instantiate, initialise and step in a folder named ``José #%& x`` through
    fmpy; the displacement is the native FMU's in the same folder name (measured: equal;
    bound 1e-15)."""
    w = {}
    for kind in ("railtrack", "native"):
        res = run_in_folder(fmus[kind], tmp_path / kind / ODD)
        assert res.returncode == 0, f"{kind}: status {res.returncode}: {res.stderr[-800:]}"
        w[kind] = float(res.stdout.split()[-1])
    assert abs(w["railtrack"] - w["native"]) <= 1e-15 * w["native"], w


def c_host(host, folder, guid, *args, preload=True, ident="RailTrack"):  # noqa: F811
    env = {"PYTHONHOME": sys.base_prefix, "PYTHONPATH": PYTHON_SITE,
           "PYTHONDONTWRITEBYTECODE": "1", "FMU_RESOURCES": (folder / "resources").as_uri()}
    if preload:
        env["LD_PRELOAD"] = str(libpython())
    return subprocess.run([str(host), "2", str(folder / "binaries" / "linux64" / f"{ident}.so"),
                           guid, "medium", *map(str, args)], env=env, capture_output=True,
                          text=True, timeout=600)


def guid_of(folder):
    return ET.parse(folder / "modelDescription.xml").getroot().get("guid")


@needs_libpython
def test_odd_extraction_path_in_the_c_host_agrees_with_the_native_fmu(
        host, odd_folders, tmp_path):  # noqa: F811
    """The C host hands over the percent-encoded URI (``%C3%A9``, ``%20``, ``%23``, ``%25``,
    ``%26``); 400 steps under a random force history equal the native FMU's in the same
    host and folder name, relative to the range (measured 1.3e-15; bound 8e-15, as for
    PythonFMU in an ASCII folder)."""
    uri = (odd_folders["railtrack"] / "resources").as_uri()
    assert all(e in uri for e in ("%C3%A9", "%20", "%23", "%25", "%26")), uri
    rng = np.random.default_rng(2121)
    force = 1e5 + np.cumsum(rng.normal(0.0, 500.0, 400))
    steps = tmp_path / "steps.txt"
    steps.write_text("".join(f"1e-4 {float(F)!r}\n" for F in force))
    out = {}
    for kind, ident in (("railtrack", "RailTrack"), ("native", "RailTrackNative")):
        folder = odd_folders[kind]
        res = c_host(host, folder, guid_of(folder), "run", steps, tmp_path / f"{kind}.txt",
                     preload=kind == "railtrack", ident=ident)
        assert res.returncode == 0, f"{kind}: {res.stderr[-1000:]}"
        out[kind] = np.loadtxt(tmp_path / f"{kind}.txt")
    err = np.max(np.abs(out["railtrack"] - out["native"])) / np.ptp(out["native"])
    assert err <= 8e-15, f"railtrack export vs native FMU in the C host: {err:.2e}"


@needs_libpython
@pytest.mark.parametrize("preload", [True, False])
def test_c_host_clean_exits_in_the_odd_folder(host, odd_folders, preload):  # noqa: F811
    """20 processes (5 without preloading libpython: the layer links it and makes it
    global itself) of 20 instantiate/step/free cycles each, in the odd folder, no
    __pycache__: every one exits with status 0."""
    folder = odd_folders["railtrack"]
    bad = []
    for k in range(20 if preload else 5):
        res = c_host(host, folder, guid_of(folder), "cycles", 20, preload=preload)
        if res.returncode != 0 or res.stdout.strip() != "20 cycles":
            bad.append(f"run {k}: status {res.returncode}, {res.stderr[-300:]!r}")
    assert not bad, f"{len(bad)} runs failed: {bad[:3]}"


def test_memory_flat_over_300_instantiate_free_cycles(fmus):
    """Resident size over 300 instantiate/initialise/10 steps/terminate/free cycles after
    20 to warm up, in fmpy: <= 10 kB per cycle (issue 21). Measured 1.8 kB per cycle
    (PythonFMU's library with the same slave 2.7 kB, the native FMU 1.9 kB: fmpy's own
    share)."""
    res = run_python(DRIVER.format(path=str(fmus["railtrack"])) + MEMORY_PER_CYCLE)
    assert res.returncode == 0, res.stderr[-2000:]
    per_cycle = float(res.stdout.split()[-1])
    assert per_cycle <= 10e3, f"{per_cycle / 1e3:.1f} kB per instantiate/free cycle"


def test_discard_outside_the_initialised_state_and_errors_not_fatal(fmus):
    """fmi2DoStep before exit-initialisation and after fmi2Terminate: fmi2Discard (the
    slave refuses); a Python exception is fmi2Error with the exception logged, never
    fmi2Fatal: the out-of-range static_load at exit-initialisation, a String that is not
    UTF-8 (the layer's own conversion fails); after either the process goes on and a new
    instance steps as the first one, bit for bit."""
    code = DRIVER.format(path=str(fmus["railtrack"])) + """
log = []
def status(call):
    try:
        call()
        return 0
    except Exception as exc:
        return int(str(exc).split("status ")[1].split()[0])
w0 = run(instance("first"))
f = instance("outside")
got = [status(lambda: f.doStep(0.0, 1e-4))]
f.exitInitializationMode()
from ctypes import c_char_p, c_uint
got.append(status(lambda: f.fmi2SetString(f.component, (c_uint * 1)(3), 1,
                                          (c_char_p * 1)(b"m\\xffdium"))))
got.append(f.getString([3])[0].decode())
f.terminate()
got.append(status(lambda: f.doStep(0.0, 1e-4)))
f.freeInstance()
bad = instance("bad", static_load=1.0)
got.append(status(bad.exitInitializationMode))
bad.freeInstance()
gc.collect()
got.append(run(instance("again")) == w0)
print(got)
"""
    res = run_python(code)
    assert res.returncode == 0, f"status {res.returncode}: {res.stderr[-2000:]}"
    assert res.stdout.split("\n")[-2] == "[2, 3, 'medium', 2, 3, True]"


STEPPER = """
import json, sys
import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
md = read_model_description(path)
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="varied")
f.instantiate()
f.setupExperiment(startTime=0.0)
f.setString([3], ["soft"])
f.setReal([4], [83.5e3])          # between grid loads: the blend of two fits
f.enterInitializationMode()
f.exitInitializationMode()
rng = np.random.default_rng(3000)
hs = rng.choice([1e-4, 2e-4, 5e-5, 3.7e-5], n)
force = 83.5e3 + np.cumsum(rng.normal(0.0, 400.0, n))
rates = rng.normal(0.0, [2e5, 1e8, 1e11], (n, 3)) * (rng.random((n, 1)) < 0.5)
rows, t = [], 0.0
for k in range(n):
    if k % 300 == 150:            # a rejected trial step, rolled back (the harness's pattern)
        s = f.getFMUstate()
        f.setReal([0], [force[k] + 5e3])
        f.doStep(t, hs[k])
        f.setFMUstate(s)
        f.freeFMUstate(s)
    if k % 1000 == 500:           # a serialised state round trip
        s = f.getFMUstate()
        s2 = f.deSerializeFMUstate(f.serializeFMUstate(s))
        f.setFMUstate(s2)
        f.freeFMUstate(s)
        f.freeFMUstate(s2)
    f.setReal([0, 10, 11, 12], [force[k], *rates[k]])
    f.doStep(t, hs[k])
    t += hs[k]
    rows.append(f.getReal([1, 2]))
f.terminate()
f.freeInstance()
np.save(out, np.array(rows))
"""


def test_3000_varied_steps_bit_identical_to_the_pythonfmu_build(fmus, tmp_path):
    """3000 steps of four sizes, a random force walk with random Taylor rates (half the
    steps), pad soft at 83.5 kN (a blend), a rolled-back trial step every 300 and a
    serialised-state round trip every 1000: the railtrack build equals the PythonFMU build
    bit for bit; both equal the native FMU to 8.7e-16 of the displacement range and
    2.5e-15 of the velocity range (measured; bounds 5e-15, 1e-14)."""
    out = {}
    for kind in fmus:
        res = subprocess.run([sys.executable, "-c", STEPPER, str(fmus[kind]), "3000",
                              str(tmp_path / f"{kind}.npy")], capture_output=True, text=True,
                             timeout=600)
        assert res.returncode == 0, f"{kind}: {res.stderr[-1500:]}"
        out[kind] = np.load(tmp_path / f"{kind}.npy")
    assert out["railtrack"].shape == (3000, 2)
    assert np.array_equal(out["railtrack"], out["pythonfmu"])
    err = np.max(np.abs(out["railtrack"] - out["native"]), axis=0) / np.ptp(out["native"],
                                                                            axis=0)
    assert err[0] <= 5e-15 and err[1] <= 1e-14, err


def test_bad_export_name_is_a_parameter_error(tmp_path):
    from railtrack.errors import ParameterError
    with pytest.raises(ParameterError, match="export must be one of pythonfmu, railtrack, "
                                             "got 'cffi'"):
        build_fmu(tmp_path, export="cffi")


def test_layer_exports_the_fmi2_cosimulation_api(tmp_path):
    """Compiled with the build's flags (C99, -Wall -Wextra -Werror): exactly the FMI 2.0
    common and co-simulation functions are exported, nothing else."""
    lib = build_export_library(tmp_path / "layer.so")
    names = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True,
                           text=True).stdout
    exported = sorted(ln.split()[-1] for ln in names.splitlines() if " T " in ln)
    assert exported == sorted(FMI2_CS_FUNCTIONS), exported


# the FMI 2.0 standard's common and co-simulation functions (section 2.1, 4.2)
FMI2_CS_FUNCTIONS = tuple("""
    fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
    fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate
    fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal
    fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate
    fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate
    fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives
    fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus
    fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus""".split())


def test_export_choice(monkeypatch):
    """railtrack's layer by default where it can be built; RAILTRACK_FMU_EXPORT and the
    keyword choose; without a C compiler the default falls back to PythonFMU's, warned."""
    from railtrack.fmu.pyexport import export_choice
    monkeypatch.delenv("RAILTRACK_FMU_EXPORT", raising=False)
    assert export_choice() == "railtrack"
    monkeypatch.setenv("RAILTRACK_FMU_EXPORT", "pythonfmu")
    assert export_choice() == "pythonfmu" and export_choice("railtrack") == "railtrack"
    monkeypatch.delenv("RAILTRACK_FMU_EXPORT")
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.warns(UserWarning, match="PythonFMU's export layer"):
        assert export_choice() == "pythonfmu"


OTHER_PYTHON = """
import ctypes, sys
lib = ctypes.CDLL(sys.argv[1])
LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                       ctypes.c_char_p)
log = []
logger = LOG(lambda env, name, status, category, msg: log.append((status, msg.decode())))
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOG), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]
callbacks = Callbacks(logger, None, None, None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = lib.fmi2Instantiate(b"other", 1, b"", sys.argv[2].encode(), ctypes.byref(callbacks), 0, 0)
print(c is None, log)
"""


def other_python():
    """Another CPython 3 on the PATH than the one running the tests, or None."""
    import shutil
    for minor in range(6, 20):
        name = f"python3.{minor}"
        if minor != sys.version_info.minor and shutil.which(name) and subprocess.run(
                [name, "-c", "import ctypes"], capture_output=True).returncode == 0:
            return name
    return None


@pytest.mark.skipif(other_python() is None, reason="no other Python 3 version on the PATH")
def test_another_python_version_is_refused_at_instantiate(odd_folders):
    """A process running another Python version than the build's (its libpython already
    in the process): fmi2Instantiate returns NULL with the reason logged, no crash."""
    folder = odd_folders["railtrack"]
    res = subprocess.run([other_python(), "-c", OTHER_PYTHON,
                          str(folder / "binaries" / "linux64" / "RailTrack.so"),
                          (folder / "resources").as_uri()], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 0, res.stderr[-1000:]
    want = f"built for Python {sys.version_info.major}.{sys.version_info.minor}, the process runs"
    assert res.stdout.startswith("True [(3, ") and want in res.stdout, res.stdout
