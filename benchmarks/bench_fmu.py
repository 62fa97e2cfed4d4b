"""Microseconds per FMU step (setReal + doStep + getReal) through fmpy for the PythonFMU and
the native FMU, and per step of the native FMU in the C host of the tests (no Python in the
process), against the same fitted model stepped in-process with numpy; prints the ratios.
Also the native FMU at a load between grid loads (the blend of two fits) and load-scheduled
(``load_filter_frequency`` = 2 Hz: every grid model of the pad stepped).

    python benchmarks/bench_fmu.py
"""
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from railtrack.fits import load_fit, model_of
from railtrack.fmu import build_fmus
from railtrack.native import fmi_header_dir
from railtrack.statespace import zoh
from railtrack.track import load_parameters

N = 50_000
N_HOST = 5_000_000
H = 1e-5
HOST = Path(__file__).resolve().parent.parent / "tests" / "c_host" / "host.c"


def fmu_loop(path, raw=False, start=None):
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    for name, value in (start or {}).items():
        fmu.setReal([vr[name]], [value])
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    f_in, w_out = [vr["contact_force"]], [vr["rail_displacement"]]
    t = 0.0
    start = time.perf_counter()
    if raw:  # fmpy's fmi2* wrappers with ctypes arrays made once (what a lean master does)
        from ctypes import c_double, c_uint
        c, vf, vw = fmu.component, (c_uint * 1)(*f_in), (c_uint * 1)(*w_out)
        val, out = (c_double * 1)(), (c_double * 1)()
        for k in range(N):
            val[0] = 1e5 + 1e3 * np.sin(k * 1e-3)
            fmu.fmi2SetReal(c, vf, 1, val)
            fmu.fmi2DoStep(c, t, H, 1)
            fmu.fmi2GetReal(c, vw, 1, out)
            t += H
    else:
        for k in range(N):
            fmu.setReal(f_in, [1e5 + 1e3 * np.sin(k * 1e-3)])
            fmu.doStep(t, H)
            fmu.getReal(w_out)
            t += H
    elapsed = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    return elapsed / N


def host_loop(path, tmp, spec="medium"):
    exe = Path(tmp) / "host"
    subprocess.run(["cc", "-std=c99", "-O2", "-D_POSIX_C_SOURCE=199309L",
                    f"-I{fmi_header_dir()}", str(HOST), "-o", str(exe), "-ldl"], check=True)
    md = read_model_description(path)
    lib = Path(extract(path)) / "binaries" / "linux64" / "RailTrackNative.so"
    out = subprocess.run([str(exe), "2", str(lib), md.guid, spec, "bench", str(N_HOST)],
                         env={}, capture_output=True, text=True, check=True).stdout
    return float(out.split()[0]) * 1e-9


def numpy_loop(doc):
    ss = model_of(doc)
    Phi, Gam = zoh(ss, H)
    C, x = ss.C, np.zeros(ss.order)
    start = time.perf_counter()
    for k in range(N):
        x = Phi @ x + Gam * (1e3 * np.sin(k * 1e-3))
        float(C @ x)
    return (time.perf_counter() - start) / N


def main():
    params = load_parameters()
    with tempfile.TemporaryDirectory() as tmp:
        paths = build_fmus(tmp, kinds=("python", "native"))
        t_py = fmu_loop(str(paths["python"]))
        t_nat = fmu_loop(str(paths["native"]))
        t_py_raw = fmu_loop(str(paths["python"]), raw=True)
        t_nat_raw = fmu_loop(str(paths["native"]), raw=True)
        t_host = host_loop(str(paths["native"]), tmp)
        t_host_blend = host_loop(str(paths["native"]), tmp, "medium@55000@0")
        t_host_sched = host_loop(str(paths["native"]), tmp, "medium@100000@2")
        t_nat_sched_raw = fmu_loop(str(paths["native"]), raw=True,
                                   start={"load_filter_frequency": 2.0})
    t_np = numpy_loop(load_fit(params, "medium"))
    print(f"PythonFMU step (set+doStep+get via fmpy):   {t_py * 1e6:8.3f} us")
    print(f"native FMU step (set+doStep+get via fmpy):  {t_nat * 1e6:8.3f} us")
    print(f"PythonFMU step, fmpy raw fmi2* calls:       {t_py_raw * 1e6:8.3f} us")
    print(f"native FMU step, fmpy raw fmi2* calls:      {t_nat_raw * 1e6:8.3f} us")
    print(f"native FMU step in the C host:              {t_host * 1e6:8.3f} us")
    print(f"native FMU at 55 kN (blend), C host:        {t_host_blend * 1e6:8.3f} us")
    print(f"native FMU scheduled (2 Hz), C host:        {t_host_sched * 1e6:8.3f} us")
    print(f"native FMU scheduled, fmpy raw fmi2* calls: {t_nat_sched_raw * 1e6:8.3f} us")
    print(f"ratio scheduled / fixed 100 kN (C host):    {t_host_sched / t_host:8.2f}")
    print(f"in-process numpy step:                      {t_np * 1e6:8.3f} us")
    print(f"ratio PythonFMU / native (fmpy):            {t_py / t_nat:8.2f}")
    print(f"ratio PythonFMU via fmpy / in-process:      {t_py / t_np:8.2f}")


if __name__ == "__main__":
    main()
