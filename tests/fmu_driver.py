"""One driver for the FMU tests: every kind (the PythonFMU slave, the native C FMUs for FMI
2.0 and 3.0) of every family (the track FMU, the bay FMU of the rolling wheel) through fmpy,
the C host without Python (``tests/c_host/host.c``), ``fmpy simulate`` in a child process,
and edited copies of an FMU archive. Not collected by pytest (no ``test_`` prefix).
"""
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from railtrack.fmu.native import fmi_header_dir
from railtrack.statespace.fits import load_fit, model_of
from railtrack.statespace.siso import zoh

HOST_SRC = Path(__file__).parent / "c_host" / "host.c"
PADS = ("soft", "medium", "stiff")
KINDS = ("python", "native", "native3")


def unzip_all(fmus, tmp_path_factory, prefix="x"):
    """``{kind: (model description, extracted folder)}`` of ``{kind: FMU path}``."""
    return {k: (read_model_description(str(p)), extract(str(p), str(
        tmp_path_factory.mktemp(f"{prefix}_{k}")))) for k, p in fmus.items()}


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    """:func:`unzip_all` of the test module's ``fmus`` fixture (``{kind: path}``)."""
    return unzip_all(fmus, tmp_path_factory)


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    """The C host (``tests/c_host/host.c``), compiled once per test module."""
    exe = tmp_path_factory.mktemp("host") / "host"
    cmd = ["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-D_POSIX_C_SOURCE=199309L",
           f"-I{fmi_header_dir()}", str(HOST_SRC), "-o", str(exe), "-ldl"]
    subprocess.run(cmd, check=True)
    return exe


def binary(unzipped, kind):
    """The Linux binary of a native FMU and its model description."""
    md, folder = unzipped[kind]
    plat = "linux64" if kind == "native" else "x86_64-linux"
    ident = md.coSimulation.modelIdentifier
    return Path(folder) / "binaries" / plat / f"{ident}.so", md


def run_host(host, unzipped, kind, pad, *args, tool=()):
    """The C host on a native FMU (``kind`` "native": FMI 2.0, "native3": FMI 3.0), with an
    empty environment; ``tool`` (e.g. valgrind) in front."""
    lib, md = binary(unzipped, kind)
    token = md.guid if kind == "native" else md.instantiationToken
    return subprocess.run([*tool, str(host), "2" if kind == "native" else "3", str(lib), token,
                           pad, *map(str, args)], env={}, capture_output=True, text=True,
                          timeout=600)


def write_steps(path, h, force):
    """The C host's input: one ``step force`` line per step, exact decimal round trip."""
    path.write_text("".join(f"{float(a)!r} {float(b)!r}\n" for a, b in zip(h, force)))
    return path


def fmpy_simulate(path, *args):
    """``python -m fmpy simulate PATH --stop-time 0.001 ARGS`` in a child process."""
    return subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(path),
                           "--stop-time", "0.001", *map(str, args)], capture_output=True,
                          text=True, timeout=120)


def edited_fmu(src, dst, edit):
    """A copy of the FMU archive ``src`` at ``dst`` with each member's bytes passed through
    ``edit(name, data)``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, edit(item.filename, zin.read(item.filename)))
    return dst


class Instance:
    """fmpy co-simulation driver of one FMU instance, FMI 2.0 or 3.0 (any kind, any family):
    instantiated, ``start`` values set (strings through setString), initialised."""

    def __init__(self, unzipped, kind, start=None, name="wheel", logging=False):
        md, folder = unzipped[kind]
        self.md, self.v3 = md, md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        cls = FMU3Slave if self.v3 else FMU2Slave
        self.fmu = cls(guid=md.guid, unzipDirectory=folder,
                       modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate(loggingOn=logging)
        if not self.v3:
            self.fmu.setupExperiment(startTime=0.0)
        for name_, value in (start or {}).items():
            self.set(name_, value)
        self.initialise()

    def initialise(self):
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def reset(self):
        """fmi2Reset / fmi3Reset, then initialised again at t = 0."""
        self.fmu.reset()
        if not self.v3:
            self.fmu.setupExperiment(startTime=0.0)
        self.initialise()

    def set(self, name, value):
        if isinstance(value, str):
            self.fmu.setString([self.vr[name]], [value])
        else:
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([self.vr[name]], [value])

    def get(self, *names):
        vrs = [self.vr[n] for n in names]
        return list(self.fmu.getFloat64(vrs) if self.v3 else self.fmu.getReal(vrs))

    def advance(self, h, inputs):
        """Set ``inputs`` (name -> value, in order), step ``h`` from the instance's time."""
        for name, value in inputs.items():
            self.set(name, value)
        self.fmu.doStep(self.t, h)
        self.t += h
        return self.get("rail_displacement", "rail_velocity")

    def state_api(self):
        """``(get, serialise, deserialise, set)`` of the FMU state (FMI 2.0 or 3.0 names)."""
        f = self.fmu
        if self.v3:
            return f.getFMUState, f.serializeFMUState, f.deserializeFMUState, f.setFMUState
        return f.getFMUstate, f.serializeFMUstate, f.deSerializeFMUstate, f.setFMUstate

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


RATES = ("contact_force_rate", "contact_force_rate2", "contact_force_rate3")


class Slave(Instance):
    """A track FMU instance of pad ``pad`` (set before the other start values)."""

    def __init__(self, unzipped, kind, pad="medium", name="wheel", logging=False, start=None):
        super().__init__(unzipped, kind, {"pad": pad, **(start or {})}, name, logging)

    def step(self, force, h, rates=None, via_derivatives=False):
        """``contact_force`` (and its rates, as inputs or as FMI 2.0 input derivatives)
        held over one step ``h``; returns ``[rail_displacement, rail_velocity]``."""
        self.set("contact_force", force)
        if rates is not None and via_derivatives:
            self.fmu.setRealInputDerivatives([0, 0, 0], [1, 2, 3], list(rates))
        as_inputs = rates is not None and not via_derivatives
        return self.advance(h, dict(zip(RATES, rates)) if as_inputs else {})


class Bay(Instance):
    """A bay FMU instance: the wheel at ``position`` moving at ``speed``."""

    def __init__(self, unzipped, kind, start=None, logging=False):
        super().__init__(unzipped, kind, start, name="bay", logging=logging)

    def step(self, h, force, rates=(0.0, 0.0, 0.0), position=0.0, speed=0.0):
        return self.advance(h, {"contact_force": force, **dict(zip(RATES, rates)),
                                "wheel_position": position, "wheel_speed": speed})


def steps_and_forces(n, seed):
    """Variable steps (5e-6 to 2e-4 s, changing every step) and a random force history."""
    rng = np.random.default_rng(seed)
    h = rng.choice([5e-6, 1e-5, 2.5e-5, 5e-5, 1e-4, 2e-4], size=n) * rng.uniform(0.9, 1.1, n)
    force = 1e5 + np.cumsum(rng.normal(0.0, 500.0, n))
    return h, force


def reference_run(params, pad, forces, h):
    """The fitted model stepped in-process (scipy's expm) under ``forces`` held over the
    steps ``h`` (s, one value or one per force): total displacement and velocity."""
    doc = load_fit(params, pad)
    ss = model_of(doc)
    x = np.zeros(ss.order)
    out = []
    fixed = zoh(ss, h) if np.ndim(h) == 0 else None
    for k, F in enumerate(forces):
        Phi, Gam = fixed or zoh(ss, h[k])
        dF = F - doc["static_load"]
        x = Phi @ x + Gam * dF
        out.append((doc["static_deflection"] + ss.C @ x, ss.C @ (ss.A @ x) + ss.C @ ss.B * dF))
    return np.array(out)


def run_python(code, timeout=300):
    """``code`` in a fresh Python process (a crash there fails the test, not the suite)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, cwd=Path(__file__).parent)


# fmpy's FMU2Slave driving one instance, for the child processes of the host tests
DRIVER = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path = sys.argv[1] if len(sys.argv) > 1 else {path!r}
md = read_model_description(path)
folder = extract(path)

def instance(name, static_load=None):
    f = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    f.instantiate()
    f.setupExperiment(startTime=0.0)
    if static_load is not None:
        f.setReal([4], [static_load])
    f.enterInitializationMode()
    return f

def run(f, n=10, force=1.1e5):
    f.exitInitializationMode()
    t = 0.0
    for i in range(n):
        f.setReal([0], [force])
        f.doStep(t, 1e-4)
        t += 1e-4
    w = f.getReal([1])[0]
    f.terminate()
    f.freeInstance()
    return w
"""

MEMORY_PER_CYCLE = """
def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096
for k in range(20):
    run(instance(f"warm{k}"))
gc.collect()
before = rss()
for k in range(300):
    run(instance(f"i{k}"))
gc.collect()
print((rss() - before) / 300)
"""
"""Appended to :data:`DRIVER`: prints the growth of the resident size per
instantiate/initialise/10 steps/terminate/free cycle (B), over 300 cycles after 20."""
