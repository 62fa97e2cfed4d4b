"""The track FMUs, built fresh, of every kind: the PythonFMU slave (``python``, RailTrack.fmu)
and the native C FMUs (``native``: FMI 2.0, ``native3``: FMI 3.0), driven through one fmpy
driver (``tests/fmu_driver.py``): conformance, exactness, behaviour. Where the kinds promise
the same, one test runs on every kind; where they differ (the PythonFMU cannot refuse a
setter, and says fmi2Fatal from exit-initialisation), the test says what each kind does.
The native FMUs' own checks (C host, polynomial forces, model exchange, rebuild, valgrind,
Windows) are in ``tests/test_native_fmu.py``.
"""
import ast
import contextlib

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

from fmu_driver import (KINDS, Slave, edited_fmu, fmpy_simulate, reference_run, run_python,
                        steps_and_forces, unzipped)  # noqa: F401 (a fixture)
from railtrack.fmu.build import build_fmus
from railtrack.fmu.pyexport import EXCEPTION_STATUS, export_choice
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.fits import load_fit


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("fmus"))


@pytest.mark.parametrize("kind", KINDS)
def test_fmpy_validate_finds_no_problem(fmus, unzipped, kind):
    import zipfile
    assert validate_fmu(str(fmus[kind])) == []
    md = unzipped[kind][0]
    v = {x.name: x for x in md.modelVariables}
    assert v["contact_force"].valueReference == 0 and v["rail_displacement"].valueReference == 1
    assert v["rail_velocity"].valueReference == 2 and v["pad"].valueReference == 3
    assert v["static_load"].valueReference == 4
    assert v["contact_force"].unit == "N" and v["rail_displacement"].unit == "m"
    assert v["rail_velocity"].unit == "m/s"
    assert v["contact_force"].causality == "input" and v["pad"].causality == "parameter"
    assert v["static_load"].causality == "parameter"
    assert float(v["contact_force"].start) == 100e3
    if kind != "python":
        assert md.defaultExperiment.stepSize is not None
        assert (v["static_load"].min, v["static_load"].max) == ("20000.0", "142500.0")
        assert v["static_load"].start == "100000.0"
        for vr, name in ((10, "contact_force_rate"), (11, "contact_force_rate2"),
                         (12, "contact_force_rate3")):
            assert v[name].valueReference == vr and v[name].causality == "input"
            assert float(v[name].start) == 0.0
        with zipfile.ZipFile(fmus[kind]) as z:
            names = z.namelist()
        assert "documentation/index.html" in names
        assert any(n.startswith("sources/") and n.endswith(".c") for n in names)
    if kind == "native":
        assert md.coSimulation.canInterpolateInputs
    if kind == "native3":
        assert v["contact_force_rate"].derivative is v["contact_force"]
        assert v["contact_force_rate2"].derivative is v["contact_force_rate"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_static_load_keeps_the_static_deflection_exactly(params, unzipped, pad, kind):
    s = Slave(unzipped, kind, pad)
    w0 = load_fit(params, pad)["static_deflection"]
    assert s.get("rail_displacement", "static_deflection") == [w0, w0]
    for _ in range(50):
        w, v = s.step(params.load, 1e-4)
        assert w == w0 and v == 0.0
    s.close()


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("pad", ["soft", "stiff"])
def test_force_steps_equal_the_in_process_model(params, unzipped, pad, kind):
    h = [1e-5] * 300 + [3e-5] * 200 + [1e-4] * 100  # variable communication steps
    rng = np.random.default_rng(1)
    forces = params.load + np.concatenate([np.full(300, 5e3), rng.normal(0, 2e3, 300)])
    s = Slave(unzipped, kind, pad)
    got = np.array([s.step(F, hi) for F, hi in zip(forces, h)])
    s.close()
    w0 = load_fit(params, pad)["static_deflection"]
    dyn_ref = reference_run(params, pad, forces, h)[:, 0] - w0  # the same steps in-process
    dyn_got = got[:, 0] - w0
    # measured 1.2e-14 of the largest dynamic displacement (every kind)
    assert np.max(np.abs(dyn_got - dyn_ref)) <= 5e-14 * np.max(np.abs(dyn_ref))


def test_harmonic_response_matches_the_analytical_receptance(params, unzipped):
    """Steady-state amplitude and phase of the dynamic displacement, 6–700 Hz, within 1 %."""
    h = 1e-5
    s = Slave(unzipped, "python", "medium")
    for f in (8.0, 40.0, 120.0, 250.0, 480.0, 700.0):
        n_settle = int(round(0.25 / h))
        n_fit = int(round(max(4 / f, 0.02) / h))
        t = (np.arange(n_settle + n_fit) + 0.5) * h  # ZOH: force held at mid-step value
        dF = 1e3 * np.sin(2 * np.pi * f * t)
        w = np.array([s.step(params.load + F, h)[0] for F in dF])[n_settle:]
        te = (np.arange(n_settle + n_fit) + 1.0)[n_settle:] * h  # outputs at step ends
        # lock-in with a drift term for the slow tail of the transient
        basis = np.column_stack([np.sin(2 * np.pi * f * te), np.cos(2 * np.pi * f * te),
                                 np.ones_like(te), te])
        a, b, *_ = np.linalg.lstsq(basis, w, rcond=None)[0]
        measured = complex(a, b) / 1e3  # sin response = Re α sin + Im α cos
        alpha = rail_receptance(params, "medium", [f], "causal").alpha[0]
        assert abs(measured - alpha) <= 0.01 * abs(alpha), f
    s.close()


@pytest.mark.parametrize("kind", KINDS)
def test_instances_are_independent(params, unzipped, kind):
    """Two instances (soft, stiff) stepped interleaved: each equals the fit stepped
    in-process and, bit for bit, an instance stepped alone."""
    h, fa = steps_and_forces(200, seed=11)
    fb = 2e5 - fa
    a, b = Slave(unzipped, kind, "soft", "w1"), Slave(unzipped, kind, "stiff", "w2")
    ga, gb = [], []
    for x, y, hi in zip(fa, fb, h):  # interleaved calls
        ga.append(a.step(x, hi))
        gb.append(b.step(y, hi))
    a.close(), b.close()
    for pad, f, g in (("soft", fa, ga), ("stiff", fb, gb)):
        # measured 6.8e-13 (PythonFMU), 1.5e-13 (native) of each value
        assert np.allclose(g, reference_run(params, pad, f, h), rtol=3e-12, atol=1e-16)
        s = Slave(unzipped, kind, pad)
        assert [s.step(x, hi) for x, hi in zip(f, h)] == g
        s.close()


@pytest.mark.parametrize("kind", KINDS)
def test_state_round_trip_and_reset_to_the_start_values(params, unzipped, kind):
    """The FMU state got and set, and serialised and restored: the next steps repeat bit for
    bit (the state vector came back too); after fmi2Reset/fmi3Reset the instance is at the
    start values again (pad medium, its static deflection)."""
    s = Slave(unzipped, kind, "soft")
    get, ser, deser, put = s.state_api()
    for _ in range(100):
        s.step(1.08e5, 1e-5)
    state = get()
    blob = ser(state)
    t_saved = s.t
    after = [s.step(0.95e5, 2e-5) for _ in range(30)]
    put(state)
    s.t = t_saved
    assert [s.step(0.95e5, 2e-5) for _ in range(30)] == after
    put(deser(blob))
    s.t = t_saved
    assert [s.step(0.95e5, 2e-5) for _ in range(30)] == after
    (s.fmu.freeFMUState if s.v3 else s.fmu.freeFMUstate)(state)
    s.reset()
    w0 = load_fit(params, "medium")["static_deflection"]   # reset: back to the start values
    assert s.get("rail_displacement") == [w0]
    assert s.step(params.load, 1e-5) == [w0, 0.0]
    s.close()


# the PythonFMU can only say fmi2Fatal (railtrack's export layer: fmi2Error) from
# exitInitializationMode and shows messages only with logging on (README); the native
# FMUs say fmi2Error/fmi3Error (status 3)
BAD_START = {
    "python": [(["pad", "hard"], "unknown pad 'hard'"),
               (["static_load", "10000"], "static_load = 10000.0 N is outside the range served "
                "with pad 'medium': allowed 20000 to 142500 N"),
               (["static_load", "150000"], "allowed 20000 to 142500"),
               (["load_filter_frequency", "25"], "load_filter_frequency = 25.0 Hz is outside "
                "the allowed range 0 to 20 Hz"),
               (["contact_force", "nan"], "contact_force must be")],
    "native": [(["pad", "hard"], "unknown pad 'hard'"),
               (["static_load", "10000"], "static_load = 10000 N is outside the loads pad "
                "'medium' serves: allowed 20000"),
               (["static_load", "150000"], "static_load = 150000 N is outside"),
               (["load_filter_frequency", "25"], "load_filter_frequency = 25 Hz is outside its "
                "range: allowed 0 to 20 Hz"),
               (["contact_force", "nan"], "contact_force must be finite")]}
BAD_START["native3"] = BAD_START["native"]


@pytest.mark.parametrize("kind,start,needle", [(k, s, n) for k in KINDS for s, n in BAD_START[k]])
def test_bad_start_values_stop_fmpy_simulate(fmus, kind, start, needle):
    logging = ["--debug-logging"] if kind == "python" else []
    res = fmpy_simulate(fmus[kind], *logging, "--start-values", *start)
    assert res.returncode != 0
    assert needle in res.stdout + res.stderr, res.stdout + res.stderr
    status = EXCEPTION_STATUS[export_choice()] if kind == "python" else 3
    fmi = "fmi3" if kind == "native3" else "fmi2"
    assert f"{fmi}ExitInitializationMode failed with status {status}" in res.stderr


REFUSED_STEP = {
    "python": [("nan", "finite"), ("inf", "finite"), ("zero_step", "step size"),
               ("negative_step", "step size"), ("backwards", "backwards")],
    "native": [("nan", "must be finite"), ("inf_rate", "contact_force_rate must be finite"),
               ("zero_step", "step size"), ("negative_step", "step size"),
               ("backwards", "backwards"), ("gap", "previous one ended")]}
REFUSED_STEP["native3"] = REFUSED_STEP["native"]


@pytest.mark.parametrize("kind,what,needle",
                         [(k, w, n) for k in KINDS for w, n in REFUSED_STEP[k]])
def test_refused_step_is_a_discard_with_a_reason_and_the_instance_goes_on(
        unzipped, capfd, kind, what, needle):
    s, ref = Slave(unzipped, kind, logging=True), Slave(unzipped, kind)
    s.step(1.02e5, 1e-4), ref.step(1.02e5, 1e-4)
    force = {"nan": np.nan, "inf": np.inf}.get(what, 1.01e5)
    h = {"zero_step": 0.0, "negative_step": -1e-5}.get(what, 1e-4)
    t = {"backwards": -1e-3, "gap": s.t + 1e-3}.get(what, s.t)
    s.set("contact_force", force)
    if what == "inf_rate":
        s.set("contact_force_rate", np.inf)
    with pytest.raises(Exception, match="status 2"):
        s.fmu.doStep(t, h)
    assert needle in "".join(capfd.readouterr())
    if kind != "python":
        s.set("contact_force_rate", 0.0)
    assert s.step(0.99e5, 1e-4) == ref.step(0.99e5, 1e-4)   # state untouched by the refusal
    s.close(), ref.close()


@pytest.mark.parametrize("kind", KINDS)
def test_fixed_parameters_after_initialisation_and_bad_references_are_refused(
        params, unzipped, capfd, kind):
    """pad and static_load set after initialisation, and an unknown value reference: logged,
    the value kept, no crash; the PythonFMU answers fmi2OK to the setters and NaN to the
    reference (pythonfmu 0.7 cannot fail them), the native FMUs status 3. The instance then
    steps as one that was left alone."""
    a, b = Slave(unzipped, kind, "medium", "a", logging=True), Slave(unzipped, kind, "medium", "b")
    for _ in range(20):
        a.step(params.load + 3e3, 1e-5), b.step(params.load + 3e3, 1e-5)
    native = kind != "python"

    def refused():
        return pytest.raises(Exception, match="status 3") if native else contextlib.nullcontext()
    with refused():
        a.set("pad", "soft")
    with refused():
        a.set("static_load", 90e3)
    getter = a.fmu.getFloat64 if a.v3 else a.fmu.getReal
    for _ in range(2):
        if native:
            with refused():
                getter([999])
        else:
            assert np.isnan(getter([999])[0])
    log = "".join(capfd.readouterr())
    assert "pad is a fixed parameter" in log
    assert native or "static_load is a fixed parameter" in log
    assert "unknown Real value reference 999" in log
    assert list(a.fmu.getString([a.vr["pad"]])) in ([b"medium"], ["medium"])
    assert a.step(params.load - 1e3, 1e-5) == b.step(params.load - 1e3, 1e-5)
    a.close(), b.close()


TWO_FMUS = """
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
steps = {steps!r}

def run(*paths):
    fmus = []
    for k, path in enumerate(paths):
        md = read_model_description(path)
        f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), instanceName=f"w{{k}}",
                      modelIdentifier=md.coSimulation.modelIdentifier)
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        fmus.append(f)
    t, out = 0.0, []
    for force, h in steps:
        for f in fmus:
            f.setReal([0], [force])
            f.doStep(t, h)
        out.append([f.getReal([1])[0] for f in fmus])
        t += h
    return out

print(repr(run(*{paths!r})))
"""


def test_two_fmus_with_other_models_in_one_process_each_step_their_own(fmus, tmp_path):
    """RailTrack.fmu and a copy whose slave is the same text but whose track models
    (``resources/railtrack_fmu_models.py``) add 1 m to the displacement, instantiated one
    after the other in one process and stepped interleaved: each steps its own FMU's models
    (the entry script loads the slave once per text of both files), the copy exactly 1 m
    above the original, the original bit for bit as alone in its process."""
    old = b"out = [self.w00 + y, yd + self.cb * dF_end]"
    new = b"out = [self.w00 + y + 1.0, yd + self.cb * dF_end]"

    def edit(name, data):
        if name != "resources/railtrack_fmu_models.py":
            return data
        assert data.count(old) == 1
        return data.replace(old, new)

    other = edited_fmu(fmus["python"], tmp_path / "other.fmu", edit)
    h, f = steps_and_forces(30, seed=5)
    steps = [(float(x), float(y)) for x, y in zip(f, h)]
    runs = []
    for paths in ([str(fmus["python"])], [str(fmus["python"]), str(other)]):
        res = run_python(TWO_FMUS.format(steps=steps, paths=paths))
        assert res.returncode == 0, res.stderr[-2000:]
        runs.append(np.array(ast.literal_eval(res.stdout.strip().splitlines()[-1])))
    alone, both = runs
    assert np.array_equal(both[:, 0], alone[:, 0])
    assert np.array_equal(both[:, 1], alone[:, 0] + 1.0)


def test_corrupt_fit_resource_stops_at_initialisation(fmus, tmp_path):
    edited = edited_fmu(fmus["python"], tmp_path / "edited.fmu", lambda name, data: data[
        : len(data) // 2] if name.endswith("railtrack_fits/soft.json") else data)
    res = fmpy_simulate(edited, "--debug-logging")
    assert res.returncode != 0
    assert "railtrack_fits/soft.json is missing or corrupt" in res.stdout + res.stderr


def test_refused_steps_do_not_leak(params, unzipped):
    """pythonfmu 0.7 keeps every logged text alive: the slave reuses its reason texts."""
    def rss_kb():  # current resident size (ru_maxrss is a peak: earlier tests could hide growth)
        with open("/proc/self/status") as f:
            return int(next(line for line in f if line.startswith("VmRSS")).split()[1])

    s = Slave(unzipped, "python", "medium", logging=True)
    s.fmu.setReal([s.vr["contact_force"]], [np.nan])

    def refuse(n):
        for _ in range(n):
            with pytest.raises(Exception, match="status 2"):
                s.fmu.doStep(s.t, 1e-5)
    refuse(2000)
    before = rss_kb()
    refuse(20000)
    grown = rss_kb() - before
    s.close()
    assert grown * 1024 / 20000 < 16, f"{grown} kB for 20000 refused steps"


def test_simulate_fmu_with_an_input_table(params, fmus):
    h, T = 1e-4, 0.05
    inp = np.array([(0.0, params.load), (0.01, params.load), (0.01, params.load + 1e4),
                    (T, params.load + 1e4)],
                   dtype=[("time", np.float64), ("contact_force", np.float64)])
    res = simulate_fmu(str(fmus["python"]), start_values={"pad": "stiff"}, input=inp,
                       output=["rail_displacement"], step_size=h, stop_time=T,
                       output_interval=h)
    n = res.size - 1
    ref = {}
    for k1 in (100, 101):  # the switching step, depending on how fmpy samples the table
        forces = np.where(np.arange(n) >= k1, params.load + 1e4, params.load)
        ref[k1] = reference_run(params, "stiff", forces, h)[:, 0]
    got = res["rail_displacement"][1:]
    assert min(np.max(np.abs(got - r)) for r in ref.values()) <= 1e-12
    # and the final value approaches the static compliance
    doc = load_fit(params, "stiff")
    assert got[-1] - doc["static_deflection"] > 0
