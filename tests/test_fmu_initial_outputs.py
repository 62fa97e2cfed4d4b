"""The outputs right after exit-initialisation when the host set a contact_force other than
static_load: the velocity carries the force's direct feed-through (the fit's C B ΔF) as in
every later step. Reference: the outputs after a vanishing step (1e-10 s) under the same
held force, which the exact ZOH gives independently of the initial-output code; and the
two FMU kinds must agree."""
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from railtrack.fmu import build_fmus


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("initial_outputs"), kinds=("python", "native"))


def start(path, values):
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="init")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr[k] for k in values], list(values.values()))
    fmu.exitInitializationMode()
    return fmu, [vr["rail_displacement"], vr["rail_velocity"]]


@pytest.mark.parametrize("kind", ["python", "native"])
@pytest.mark.parametrize("f_filter", [0.0, 2.0])
def test_initial_velocity_has_the_force_feed_through(fmus, kind, f_filter):
    values = {"static_load": 55e3, "load_filter_frequency": f_filter, "contact_force": 60e3}
    fmu, out = start(fmus[kind], values)
    w_init, v_init = fmu.getReal(out)
    fmu.doStep(0.0, 1e-10)
    w_step, v_step = fmu.getReal(out)
    fmu.terminate()
    fmu.freeInstance()
    other, out_o = start(fmus["native" if kind == "python" else "python"], values)
    v_other = other.getReal(out_o)[1]
    other.terminate()
    other.freeInstance()
    # over 1e-10 s the velocity changes by a(0) h: measured 1e-5 of it
    assert v_step != 0.0
    assert abs(v_init - v_step) <= 5e-5 * abs(v_step), \
        f"{kind}: initial velocity {v_init!r} m/s, after 1e-10 s {v_step!r} m/s"
    assert abs(v_init - v_other) <= 1e-12 * abs(v_step), \
        f"initial velocity {kind} {v_init!r}, the other kind {v_other!r} m/s"
    assert abs(w_init - w_step) <= 1e-9 * abs(w_step), (w_init, w_step)


@pytest.mark.parametrize("kind", ["python", "native"])
def test_initialisation_mode_shows_the_load_set_so_far(fmus, kind):
    """A host may read calculated values and outputs in initialisation mode (to place its
    wheel, say): after setting pad and static_load they are those of that load, the same
    as after exit-initialisation (at rest: rail_displacement = static_deflection), not the
    start values' 100 kN."""
    md = read_model_description(str(fmus[kind]))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus[kind])),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="initmode")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    names = ["rail_displacement", "static_deflection"]
    at_start = fmu.getReal([vr[n] for n in names])
    fmu.setString([vr["pad"]], ["stiff"])
    fmu.setReal([vr["static_load"]], [55e3])
    in_init = fmu.getReal([vr[n] for n in names]) + fmu.getInteger([vr["fit_order"]])
    fmu.exitInitializationMode()
    after = fmu.getReal([vr[n] for n in names]) + fmu.getInteger([vr["fit_order"]])
    fmu.terminate()
    fmu.freeInstance()
    assert abs(after[0] / at_start[0] - 1) > 0.2, (at_start, after)  # 55 kN is not 100 kN
    assert in_init == after, f"{kind}: in initialisation mode {in_init}, after {after}"
