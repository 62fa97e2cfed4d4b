"""railtrack.fmu.fmicall.FastFMI2 against fmpy's own API on the built FMUs: the same outputs bit
for bit, FMU-state rollback, and every status above warning raised with the call named."""
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from railtrack.errors import RailtrackError
from railtrack.fmu.fmicall import FastFMI2, FMIDiscard, FMIStatusError
from railtrack.fmu.build import build_fmus

INPUTS = ("contact_force", "contact_force_rate", "contact_force_rate2", "contact_force_rate3")
OUTPUTS = ("rail_displacement", "rail_velocity")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("fmicall"), kinds=("python", "native"))


class Instance:
    """An initialised fmpy FMU2Slave of one FMU and its value references."""

    def __init__(self, path, name):
        md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.python = md.coSimulation.modelIdentifier == "RailTrack"

    def refs(self, names):
        return [self.vr[n] for n in names]

    def close(self, fast=None):
        if fast is not None:
            fast.free_state()
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.mark.parametrize("kind", ["native", "python"])
def test_same_outputs_as_fmpy_bit_for_bit(fmus, kind):
    """3000 steps of random size (1e-6 … 1e-3 s) and random Taylor cubics of the force:
    FastFMI2.step equals fmpy's setReal/doStep/getReal exactly, also when every third step
    is preceded by a probe step that is rolled back with save_state/restore_state."""
    n = 1000 if kind == "python" else 3000
    ref, fast_inst = Instance(fmus[kind], "ref"), Instance(fmus[kind], "fast")
    ins, outs = ref.refs(INPUTS), ref.refs(OUTPUTS)
    fast = FastFMI2(fast_inst.fmu, ins, outs, fresh_state=fast_inst.python)
    rng = np.random.default_rng(7)
    hs = 10 ** rng.uniform(-6, -3, n)
    U = np.column_stack([1.1e5 + 3e4 * rng.standard_normal(n), 1e7 * rng.standard_normal(n),
                         1e10 * rng.standard_normal(n), 1e13 * rng.standard_normal(n)])
    t, differ, y_ref = 0.0, 0, None
    try:
        for k in range(n):
            ref.fmu.setReal(ins, U[k].tolist())
            ref.fmu.doStep(t, hs[k])
            y_ref = ref.fmu.getReal(outs)
            if k % 3 == 0:  # a probe step that is undone
                fast.save_state()
                probe = fast.step(t, hs[k], U[k] * 0.5)
                fast.restore_state()
                assert probe != y_ref or not U[k].any()
            y = fast.step(t, hs[k], U[k])  # numpy array in, list out
            differ += y != y_ref
            t += hs[k]
    finally:
        ref.close()
        fast_inst.close(fast)
    assert differ == 0, f"{differ} of {n} steps differ from fmpy's API"
    assert isinstance(y, list) and len(y) == 2 and np.isfinite(y).all() and y_ref[0] != 0.0


def test_discard_raised_and_instance_usable(fmus, capsys):
    """A step backwards in time is refused by the native FMU (fmi2Discard): FMIDiscard names
    the call, status and time; the reason reaches fmpy's logger; the next valid step runs."""
    inst = Instance(fmus["native"], "discard")
    fast = FastFMI2(inst.fmu, inst.refs(INPUTS[:1]), inst.refs(OUTPUTS[:1]))
    try:
        w1 = fast.step(0.0, 1e-4, [1.2e5])
        with pytest.raises(FMIDiscard, match=r"^fmi2DoStep returned fmi2Discard at t = 0 s "
                                             r"\(step 0.0001 s\); the reason is in the FMU's log$"
                           ) as exc:
            fast.step(0.0, 1e-4, [1.2e5])
        assert exc.value.status == 2 and exc.value.call == "fmi2DoStep" and exc.value.time == 0
        assert "backwards" in capsys.readouterr().out
        w2 = fast.step(1e-4, 1e-4, [1.2e5])
        assert w2[0] != w1[0] and np.isfinite(w2[0])
    finally:
        inst.close(fast)


def test_error_status_names_the_call(fmus):
    """fmi2Error from fmi2SetReal (static_load is fixed after initialisation) and from
    fmi2GetReal (an unknown value reference): FMIStatusError, not a discard, naming the call."""
    inst = Instance(fmus["native"], "error")
    bad_in = FastFMI2(inst.fmu, inst.refs(["static_load"]), inst.refs(OUTPUTS[:1]))
    bad_out = FastFMI2(inst.fmu, inst.refs(INPUTS[:1]), [999_999])
    try:
        with pytest.raises(FMIStatusError, match=r"^fmi2SetReal returned fmi2Error at t = "
                                                 r"0 s; the reason") as exc:
            bad_in.step(0.0, 1e-4, [1e5])
        assert exc.value.status == 3 and not isinstance(exc.value, FMIDiscard)
        with pytest.raises(FMIStatusError, match=r"^fmi2GetReal returned fmi2Error at t = "
                                                 r"0.0001 s; the reason") as exc:
            bad_out.step(0.0, 1e-4, [1e5])
        assert exc.value.status == 3
    finally:
        inst.close()


def test_bad_arguments(fmus):
    inst = Instance(fmus["native"], "args")
    fast = FastFMI2(inst.fmu, inst.refs(INPUTS[:2]), inst.refs(OUTPUTS))
    try:
        with pytest.raises(RailtrackError, match=r"^FastFMI2.step: values must be 2 numbers, "
                                                 r"got \[1.0\]$"):
            fast.step(0.0, 1e-4, [1.0])
        with pytest.raises(RailtrackError, match="restore_state before save_state"):
            fast.restore_state()
        with pytest.raises(RailtrackError, match="needs an instantiated fmpy FMU2Slave"):
            FastFMI2(object(), [0], [1])
    finally:
        inst.close(fast)


@pytest.mark.parametrize("kind", ["native", "python"])
def test_use_after_free_instance_raises_not_crashes(fmus, kind):
    """fmpy's freeInstance unloads the library; FastFMI2 calls after it must raise (they
    jumped into unmapped code: segfault), and a state still saved is freed with the instance.
    Run in a subprocess so that a regression shows as a crash of that process only."""
    import subprocess
    import sys
    code = f"""
import sys
sys.path.insert(0, {str(__import__('pathlib').Path(__file__).parent)!r})
from test_fmicall import Instance, INPUTS, OUTPUTS
from railtrack.errors import RailtrackError
from railtrack.fmu.fmicall import FastFMI2
inst = Instance({str(fmus[kind])!r}, "freed")
fast = FastFMI2(inst.fmu, inst.refs(INPUTS[:1]), inst.refs(OUTPUTS), fresh_state=inst.python)
w, _ = fast.step(0.0, 1e-4, [1.1e5])
fast.save_state()
inst.fmu.terminate()
inst.fmu.freeInstance()  # with a state saved: freed by the hook, not leaked or crashed
for call in (lambda: fast.step(1e-4, 1e-4, [1.1e5]), fast.save_state, fast.restore_state,
             fast.free_state):
    try:
        call()
    except RailtrackError as exc:
        print("raised:", exc)
    else:
        print("no error")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, f"status {r.returncode}, stderr: {r.stderr[-500:]}"
    freed = ("raised: FastFMI2: the FMU instance was freed (freeInstance); make a new "
             "FastFMI2 for a new instance")
    # step and save_state refused; the saved state went with the instance (restore refused,
    # free_state has nothing left to free)
    assert r.stdout.strip().splitlines() == [
        freed, freed, "raised: restore_state before save_state: no FMU state saved",
        "no error"], r.stdout
