"""Microseconds per FMU step (set the force + doStep + get the rail displacement) for each way
of calling the FMUs from Python, for the native FMU (FMI 2.0 and 3.0) and the PythonFMU, and
for the native FMUs in the C host of the tests (no Python in its process).

Every variant steps the same precomputed force sequence at h = 1e-5 s (nothing but the calls
and the loop is timed); the variants are timed in turn, REPEAT times each, the instance reset
to equilibrium between repeats, and the min and median are printed, against two baselines
run in the same process: an empty Python loop over the same sequence, and the same fitted
model stepped in-process with numpy. All variants of one FMU end on the same output (checked).

Variants ("through fmpy" always means: the FMU is extracted, loaded and instantiated by fmpy;
what differs is what the loop calls):

  fmpy list API     ``FMU2Slave.setReal([vr], [x])``, ``doStep(t, h)``, ``getReal([vr])``
  fmpy raw wrappers fmpy's bound ``fmu.fmi2SetReal/fmi2DoStep/fmi2GetReal`` with ctypes arrays
                    made once (fmpy's status check and ctypes' argument conversion remain)
  dll, fmpy types   the functions of the library fmpy loaded (``fmu.dll.fmi2SetReal``, with
                    the argtypes fmpy set), arrays made once, statuses checked in the loop
  dll, no convert   the same library functions as fresh ctypes objects without argtypes,
                    every argument already a ctypes object (nothing converted), checked
  FastFMI2.step     railtrack.fmu.fmicall.FastFMI2: the previous variant behind a method
                    (``step(t, h, [x]) -> [w]``), what the co-simulation harness uses

``RailTrack.fmu`` with each export layer: PythonFMU's library ("PythonFMU FMI 2.0") and
railtrack's own (``railtrack.fmu.pyexport``, "railtrack export FMI 2.0"), the same slave.

Also the native FMU at a static load between grid loads (55 kN: the blend of two fits) and
load-scheduled (``load_filter_frequency`` = 2 Hz: every grid model of the pad stepped), with
the list API, FastFMI2 and in the C host.

    python benchmarks/bench_fmu.py
"""
import os
import statistics
import subprocess
import tempfile
import time
from ctypes import byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from railtrack.statespace.fits import load_fit, model_of
from railtrack.fmu.fmicall import FastFMI2
from railtrack.fmu.build import build_fmu, build_fmus
from railtrack.fmu.native import fmi_header_dir
from railtrack.statespace.siso import zoh
from railtrack.track.parameters import load_parameters

N = 20_000
REPEAT = 7
N_HOST = 5_000_000
H = 1e-5
HOST = Path(__file__).resolve().parent.parent / "tests" / "c_host" / "host.c"
TS = (np.arange(N) * H).tolist()
XS = (1e5 + 1e3 * np.sin(np.arange(N) * 1e-3)).tolist()  # force, N


def _fail(call):
    raise RuntimeError(f"{call} failed")


# --- the FMUs --------------------------------------------------------------------------------

class Slave:
    """One fmpy co-simulation instance of an FMI 2.0 or 3.0 FMU; ``reset`` back to equilibrium."""

    def __init__(self, path, start=None):
        md = read_model_description(path)
        self.start = start or {}
        self.v3 = md.fmiVersion.startswith("3")
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = (FMU3Slave if self.v3 else FMU2Slave)(
            guid=md.guid, unzipDirectory=extract(path),
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        self.fmu.instantiate()
        self._init()

    def _init(self):
        if not self.v3:
            self.fmu.setupExperiment(startTime=0.0)
        for name, value in self.start.items():  # fixed parameters: before initialisation
            (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)([self.vr[name]], [value])
        if self.v3:
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def reset(self):
        self.fmu.reset()
        self._init()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


class Slave2(Slave):
    def variants(self):
        fmu, f_in, w_out = self.fmu, self.vr["contact_force"], self.vr["rail_displacement"]
        c = fmu.component
        vi, vo = (c_uint * 1)(f_in), (c_uint * 1)(w_out)
        val, out = (c_double * 1)(), (c_double * 1)()

        def list_api():
            for t, x in zip(TS, XS):
                fmu.setReal([f_in], [x])
                fmu.doStep(t, H)
                w = fmu.getReal([w_out])[0]
            return w

        def raw_wrappers():  # fmpy raises on a status above warning
            S, D, G = fmu.fmi2SetReal, fmu.fmi2DoStep, fmu.fmi2GetReal
            for t, x in zip(TS, XS):
                val[0] = x
                S(c, vi, 1, val)
                D(c, t, H, 1)
                G(c, vo, 1, out)
                w = out[0]
            return w

        def dll_fmpy_types():
            S, D, G = fmu.dll.fmi2SetReal, fmu.dll.fmi2DoStep, fmu.dll.fmi2GetReal
            for t, x in zip(TS, XS):
                val[0] = x
                if S(c, vi, 1, val) > 1 or D(c, t, H, 1) > 1 or G(c, vo, 1, out) > 1:
                    _fail("set/doStep/get")
                w = out[0]
            return w

        def dll_no_convert():
            S, D, G = (fmu.dll[n] for n in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal"))
            for f in (S, D, G):
                f.argtypes, f.restype = None, c_int
            cc, one, tt, hh, true = c_void_p(c), c_size_t(1), c_double(), c_double(H), c_int(1)
            for t, x in zip(TS, XS):
                val[0] = x
                tt.value = t
                if S(cc, vi, one, val) > 1 or D(cc, tt, hh, true) > 1 or \
                        G(cc, vo, one, out) > 1:
                    _fail("set/doStep/get")
                w = out[0]
            return w

        fast = FastFMI2(fmu, [f_in], [w_out])

        def fastfmi2():
            step = fast.step
            for t, x in zip(TS, XS):
                w = step(t, H, (x,))[0]
            return w

        return {"fmpy list API": list_api, "fmpy raw wrappers": raw_wrappers,
                "dll, fmpy types": dll_fmpy_types, "dll, no convert": dll_no_convert,
                "FastFMI2.step": fastfmi2}


# --- FMI 3.0: fmpy list API and direct calls ----------------------------------------------

class Slave3(Slave):
    def variants(self):
        fmu, f_in, w_out = self.fmu, self.vr["contact_force"], self.vr["rail_displacement"]
        vi, vo = (c_uint * 1)(f_in), (c_uint * 1)(w_out)
        val, out = (c_double * 1)(), (c_double * 1)()

        def list_api():
            for t, x in zip(TS, XS):
                fmu.setFloat64([f_in], [x])
                fmu.doStep(t, H)
                w = fmu.getFloat64([w_out])[0]
            return w

        def dll_no_convert():
            S, D, G = (fmu.dll[n] for n in ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64"))
            for f in (S, D, G):
                f.argtypes, f.restype = None, c_int
            cc, one, tt, hh = c_void_p(fmu.component), c_size_t(1), c_double(), c_double(H)
            flags = [c_bool() for _ in range(3)]
            ev, term, early = (byref(b) for b in flags)
            last = byref(c_double())
            true = c_bool(True)
            for t, x in zip(TS, XS):
                val[0] = x
                tt.value = t
                if S(cc, vi, one, val, one) > 1 or \
                        D(cc, tt, hh, true, ev, term, early, last) > 1 or \
                        G(cc, vo, one, out, one) > 1:
                    _fail("set/doStep/get")
                w = out[0]
            return w

        return {"fmpy list API": list_api, "dll, no convert": dll_no_convert}


# --- baselines, C host, timing -----------------------------------------------------------------

def baselines(doc):
    ss = model_of(doc)
    Phi, Gam = zoh(ss, H)
    C, load = ss.C, doc["static_load"]

    def empty_loop():
        for t, x in zip(TS, XS):
            w = x
        return w

    def numpy_step():
        x_ = np.zeros(ss.order)
        for t, x in zip(TS, XS):
            x_ = Phi @ x_ + Gam * (x - load)
            w = float(C @ x_)
        return w

    return {"empty Python loop": empty_loop, "in-process numpy step": numpy_step}


def timed(groups):
    """``{group: {variant: (min us, median us, last output)}}``, the variants of all groups
    timed in turn REPEAT times (a load burst on the shared machine hits them all alike)."""
    times = {g: {v: [] for v in loops} for g, (_, loops) in groups.items()}
    last = {}
    for _ in range(REPEAT):
        for g, (slave, loops) in groups.items():
            for v, loop in loops.items():
                if slave is not None:
                    slave.reset()
                start = time.perf_counter()
                last[g, v] = loop()
                times[g][v].append((time.perf_counter() - start) / N * 1e6)
    return {g: {v: (min(r), statistics.median(r), last[g, v]) for v, r in rows.items()}
            for g, rows in times.items()}


def host_bench(exe, path, version, spec="medium"):
    md = read_model_description(path)
    folder = Path(extract(path))
    plat, token = (("linux64", md.guid) if version == 2
                   else ("x86_64-linux", md.instantiationToken))
    lib = folder / "binaries" / plat / f"{md.coSimulation.modelIdentifier}.so"
    best = []
    for _ in range(3):
        out = subprocess.run([str(exe), str(version), str(lib), token, spec, "bench",
                              str(N_HOST)], env={}, capture_output=True, text=True,
                             check=True).stdout
        best.append(float(out.split()[0]) * 1e-3)
    return min(best), statistics.median(best)


def main():
    params = load_parameters()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} "
          f"({os.cpu_count()} cores)")
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_fmus(tmp, export="pythonfmu")
        paths["railtrack export"] = build_fmu(Path(tmp) / "rt", export="railtrack")
        exe = Path(tmp) / "host"
        subprocess.run(["cc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L",
                        f"-I{fmi_header_dir()}", str(HOST), "-o", str(exe), "-ldl"], check=True)
        slaves = {"native FMI 2.0": Slave2(str(paths["native"])),
                  "native FMI 3.0": Slave3(str(paths["native3"])),
                  "PythonFMU FMI 2.0": Slave2(str(paths["python"])),
                  "railtrack export FMI 2.0": Slave2(str(paths["railtrack export"])),
                  "native FMI 2.0, 55 kN": Slave2(str(paths["native"]),
                                                  {"static_load": 55e3}),
                  "native FMI 2.0, scheduled 2 Hz": Slave2(str(paths["native"]),
                                                           {"load_filter_frequency": 2.0})}
        groups = {"baselines": (None, baselines(load_fit(params, "medium")))}
        short = ("fmpy list API", "FastFMI2.step")  # enough for the load variants
        groups.update({k: (s, {v: f for v, f in s.variants().items()
                               if "," not in k or v in short}) for k, s in slaves.items()})
        res = timed(groups)
        for s in slaves.values():
            s.close()
        host = {"native FMI 2.0": host_bench(exe, str(paths["native"]), 2),
                "native FMI 3.0": host_bench(exe, str(paths["native3"]), 3),
                "native FMI 2.0, 55 kN": host_bench(exe, str(paths["native"]), 2,
                                                    "medium@55000@0"),
                "native FMI 2.0, scheduled 2 Hz": host_bench(exe, str(paths["native"]), 2,
                                                             "medium@100000@2")}
        # two wheels at 2.5 m (the stored load grid): fixed load, and each wheel following
        # its own load (every grid fit's blocks; port 1 driven, port 2 held)
        bogie = str(build_fmus(Path(tmp) / "bogie", kinds=("native",),
                               positions=(0.0, -2.5))["native"])
        vr = {v.name: v.valueReference for v in read_model_description(bogie).modelVariables}
        host["2 wheels native FMI 2.0, 50 kN"] = host_bench(
            exe, bogie, 2, f"medium@50000@0@{vr['load_filter_frequency']}")
        host["2 wheels native FMI 2.0, scheduled 2 Hz"] = host_bench(
            exe, bogie, 2, f"medium@50000@2@{vr['load_filter_frequency']}")
    print(f"load average after:  {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    empty, np_step = (res["baselines"][k][0] for k in ("empty Python loop",
                                                        "in-process numpy step"))
    print(f"us per set + doStep + get (h = {H:g} s, {N} steps, min / median of {REPEAT}); "
          f"'x numpy' = min / min of the in-process numpy step")
    print(f"| FMU | variant | min (us) | median (us) | x numpy |")
    print("|---|---|---|---|---|")
    for v, (lo, med, _) in res["baselines"].items():
        print(f"| - | {v} | {lo:.3f} | {med:.3f} | {lo / np_step:.2f} |")
    for g in slaves:
        outs = {v: r[2] for v, r in res[g].items()}
        if len(set(outs.values())) != 1:
            raise RuntimeError(f"{g}: the variants end on different outputs {outs}")
        for v, (lo, med, _) in res[g].items():
            print(f"| {g} | {v} | {lo:.3f} | {med:.3f} | {lo / np_step:.2f} |")
    for g, (lo, med) in host.items():
        print(f"| {g} | C host (no Python; {N_HOST} steps, min / median of 3) | {lo:.4f} | "
              f"{med:.4f} | {lo / np_step:.4f} |")
    print(f"empty loop {empty:.3f} us of each row; native FMI 2.0, list API / FastFMI2.step: "
          f"{res['native FMI 2.0']['fmpy list API'][0] / res['native FMI 2.0']['FastFMI2.step'][0]:.1f}; "
          f"PythonFMU / native, list API: "
          f"{res['PythonFMU FMI 2.0']['fmpy list API'][0] / res['native FMI 2.0']['fmpy list API'][0]:.1f}")
    for v in ("fmpy list API", "FastFMI2.step"):
        pf, rt = (res[g][v][0] for g in ("PythonFMU FMI 2.0", "railtrack export FMI 2.0"))
        print(f"{v}: railtrack export {rt:.2f} us, PythonFMU {pf:.2f} us "
              f"({pf / rt:.2f} x), native {res['native FMI 2.0'][v][0]:.2f} us")
    for g in slaves:
        if "," in g:
            continue
        met = [v for v, r in res[g].items() if r[0] <= 3.0]
        print(f"goal <= 3 us through fmpy, {g}: "
              f"{'met by ' + ', '.join(met) if met else 'not met'}")
    fixed, sched = (host[f"2 wheels native FMI 2.0, {k}"][0] for k in ("50 kN",
                                                                       "scheduled 2 Hz"))
    print(f"2 wheels in the C host: load following / fixed load {sched / fixed:.1f} x")
    print(f"goal <= 0.2 us in the C host: "
          f"{'met' if host['native FMI 2.0'][0] <= 0.2 else 'not met'}")


if __name__ == "__main__":
    main()
