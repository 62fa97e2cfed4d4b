"""Microseconds per FMU step (setReal + doStep + getReal through fmpy) against the same
fitted model stepped in-process with numpy; prints the ratio.

    python benchmarks/bench_fmu.py
"""
import tempfile
import time

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from railtrack.fits import load_fit, model_of
from railtrack.fmu import build_fmu
from railtrack.statespace import zoh
from railtrack.track import load_parameters

N = 50_000
H = 1e-5


def fmu_loop(path):
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    f_in, w_out = [vr["contact_force"]], [vr["rail_displacement"]]
    t = 0.0
    start = time.perf_counter()
    for k in range(N):
        fmu.setReal(f_in, [1e5 + 1e3 * np.sin(k * 1e-3)])
        fmu.doStep(t, H)
        fmu.getReal(w_out)
        t += H
    elapsed = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    return elapsed / N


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
        path = build_fmu(tmp)
        t_fmu = fmu_loop(path)
    t_np = numpy_loop(load_fit(params, "medium"))
    print(f"FMU step (set+doStep+get via fmpy): {t_fmu * 1e6:7.2f} us")
    print(f"in-process numpy step:              {t_np * 1e6:7.2f} us")
    print(f"ratio FMU / in-process:             {t_fmu / t_np:7.2f}")


if __name__ == "__main__":
    main()
