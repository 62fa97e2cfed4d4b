"""The discrete-support (bay) FMUs: a wheel rolling over the sleepers (issue 20, item 1).

Built here from the common-pole bay fit of a closed-form receptance family
(``tests/bayref.py``, independent of the fitting code), so the references are closed
forms: held at one position the model-exchange FMU, probed as a linear system (A, B, C, D
read back from derivatives and outputs), is that family's receptance there; rolled slowly
at constant force the co-simulation follows its w0(ξ); the native FMU equals the Python
model (:class:`~railtrack.statespace.bayscheduled.BayTrack`) to round-off, FMI 3.0 equals
FMI 2.0 and the PythonFMU equals both. With the stored bay fits of the parameter set
(``models/bay_fits``) the FMU is checked against the discrete-support receptance and
statics themselves.
"""
import shutil
import zipfile
from ctypes import c_double

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model

import bayref
from fmu_driver import Bay, fmpy_simulate, host, run_host, unzipped, write_steps  # noqa: F401
from railtrack.fmu.bay import BAY2_NAME, BAY3_NAME, BAY_PY_NAME, MOVING_SPEEDS, \
    _build_bay_python, bay_variables, build_bay_native, quasi_static_table
from railtrack.fmu.native import VARIABLES
from railtrack.resources import FMU_SRC
from railtrack.statespace.bayfits import PP_EXCLUSION, fit_bay
from railtrack.statespace.bayscheduled import BayTrack
from railtrack.timedomain.cosim import _fmu_identity, ensure_fmu

Q = 100e3


def _doc(fits, pad="medium", moving=None):
    """A document of the closed-form family; its static load quasi-static (the family is no
    track to move a load on) unless ``moving`` gives a table."""
    return {**fits.to_dict(), "pad": pad, "beam": "euler-bernoulli", "static_load": Q,
            "damping": "closed-form test family", "check": {"fit_band": [1.0, 5000.0]},
            "moving_static_load": quasi_static_table() if moving is None else moving}


@pytest.fixture(scope="module")
def fits():
    return fit_bay(bayref.family(), n_samples=250)[0]


@pytest.fixture(scope="module")
def fmus(fits, tmp_path_factory):
    out = tmp_path_factory.mktemp("bay_fmus")
    docs = [_doc(fits)]
    return {"native": build_bay_native(out, docs, FMU_SRC, "2.0"),
            "native3": build_bay_native(out, docs, FMU_SRC, "3.0"),
            "python": _build_bay_python(out, docs, None)}


def probe(unzipped, position):
    """A, B, C, D of the model-exchange FMU with the wheel held at ``position`` (m): states
    set to unit vectors, the force to a unit step; and the static deflection there."""
    md, folder = unzipped["native"]
    m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="probe")
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    n = md.numberOfContinuousStates
    m.setReal([15, 16], [position, 0.0])

    def at(x, force):
        m.setContinuousStates((c_double * n)(*x), n)
        m.setReal([0], [force])
        dx = (c_double * n)()
        m.getDerivatives(dx, n)
        w, v = m.getReal([1, 2])
        return np.array(dx), w, v

    _, w0, _ = at(np.zeros(n), Q)
    A, C = np.empty((n, n)), np.empty(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        A[:, i], w, _ = at(e, Q)
        C[i] = w - w0
    B, w, _ = at(np.zeros(n), Q + 1.0)
    D = w - w0
    m.terminate()
    m.freeInstance()
    return A, B, C, D, w0


def _f_check():
    f = np.linspace(20, 2500, 1241)
    return f[np.abs(f / bayref.F_PP - 1) > PP_EXCLUSION]


@pytest.mark.parametrize("xi", [0.0, 0.17, 0.3, 0.5, 0.83, 2.4])
def test_held_at_one_position_the_fmu_is_the_receptance_there(unzipped, xi):
    A, B, C, D, w0 = probe(unzipped, xi * bayref.BAY)
    assert D == 0.0  # strictly proper: the blend has no direct term
    f = _f_check()
    s = 2j * np.pi * f
    alpha = np.array([C @ np.linalg.solve(si * np.eye(A.shape[0]) - A, B) for si in s])
    ref = bayref.alpha(f, xi % 1.0)
    err = np.abs(alpha / ref - 1).max()
    assert err < 0.02, err  # measured 0.33 % (the fit's error; the FMU adds round-off)
    assert abs(w0 / bayref.w0(xi % 1.0) - 1) < 1e-4  # measured 1.5e-5


def test_rolled_slowly_at_constant_force_it_follows_w0(unzipped):
    trk = Bay(unzipped, "native")
    V, h = 1.0, 1e-4
    w, x = [], []
    for k in range(14000):  # 1.4 m: more than two bays
        w.append(trk.step(h, Q, position=V * k * h, speed=V)[0])
        x.append(V * (k + 1) * h)
    trk.close()
    ref = bayref.w0((np.array(x) / bayref.BAY) % 1)
    assert np.abs(np.array(w) / ref - 1).max() < 0.01 * 0.01  # measured 1.5e-5


def test_rolled_slowly_under_another_force_it_adds_the_static_compliance(unzipped):
    trk = Bay(unzipped, "native")
    V, h, dF = 0.2, 1e-4, 5e3
    out = []
    for k in range(9000):  # 0.3 s settling, then 0.6 s rolling over 0.12 m
        x0 = V * k * h
        out.append((trk.step(h, Q + dF, position=x0, speed=V)[0], x0 + V * h))
    trk.close()
    w, x = np.array(out[3000:]).T
    xi = (x / bayref.BAY) % 1
    dyn = dF * np.array([bayref.compliance(v) for v in xi])
    err = np.abs((w - bayref.w0(xi) - dyn) / dyn).max()
    assert err < 0.01, err  # measured 0.015 % of the increment


def _hermite_history(n, h, V):
    """Force end values and rates of a varying force, and positions, at the step ends."""
    t = h * np.arange(n + 1)
    F = Q + 4e3 * np.sin(2 * np.pi * 230 * t) + 2e3 * np.sin(2 * np.pi * 1730 * t + 1)
    G = 4e3 * 2 * np.pi * 230 * np.cos(2 * np.pi * 230 * t) \
        + 2e3 * 2 * np.pi * 1730 * np.cos(2 * np.pi * 1730 * t + 1)
    return t, F, G, V * t


def _taylor(F0, F1, G0, G1, h):
    d = F1 - F0
    return (G0, 6 * d / h ** 2 - (4 * G0 + 2 * G1) / h, -12 * d / h ** 3 + 6 * (G0 + G1) / h ** 2)


@pytest.mark.parametrize("kind", ["native", "native3", "python"])
def test_rolling_fmu_equals_the_python_bay_model_to_round_off(fits, unzipped, kind):
    """80 m/s over 1.5 bays, a two-tone force as Hermite cubics: displacement and velocity
    (with the convection terms) of the FMU against BayTrack (polynomial hold by the
    augmented matrix exponential, another route than the FMU's closed form per block)."""
    h, V, n = 2e-5, 80.0, 560
    t, F, G, x = _hermite_history(n, h, V)
    ref = BayTrack(fits, h, Q, 0.0)
    trk = Bay(unzipped, kind)
    got, want = [], []
    for k in range(n):
        got.append(trk.step(h, F[k], _taylor(F[k], F[k + 1], G[k], G[k + 1], h), x[k], V))
        # the end position as the FMU forms it (the blend's slope jumps at the knots:
        # both must be on the same side of one)
        w = ref.step(x[k] + h * V, F[k], F[k + 1], G[k], G[k + 1])
        want.append((w, ref.velocity(F[k + 1], V)))
    trk.close()
    got, want = np.array(got), np.array(want)
    w0 = fits.static_deflection((x[1:] / fits.bay) % 1)
    dyn = np.abs(want[:, 0] - w0).max()
    assert np.abs(got[:, 0] - want[:, 0]).max() < 1e-12 * dyn  # measured 2.3e-14
    assert np.abs(got[:, 1] - want[:, 1]).max() < 1e-12 * np.abs(want[:, 1]).max()  # 5e-15


def test_velocity_is_the_rate_of_the_displacement_while_rolling(unzipped):
    """The FMU's rail velocity (convection included) integrated over a rolling run at
    80 m/s gives its change of displacement (trapezoidal integral; the blend has kinks at
    the knots, so no difference quotient)."""
    h, V, n = 2e-6, 80.0, 6000
    t, F, G, x = _hermite_history(n, h, V)
    trk = Bay(unzipped, "native")
    out = np.array([trk.step(h, F[k], _taylor(F[k], F[k + 1], G[k], G[k + 1], h), x[k], V)
                    for k in range(n)])
    trk.close()
    w, v = out.T
    integral = np.concatenate([[0.0], np.cumsum(0.5 * h * (v[1:] + v[:-1]))])
    change = w - w[0]
    assert np.abs(integral - change).max() < 5e-4 * np.abs(change).max()  # measured 8e-5


# ---- the moving static load's table in the FMUs -------------------------------------------

# c_k(V) = Re(a_k) V² + i Im(a_k) V (1 m/s): the real parts even and quadratic, the
# imaginary parts odd and linear in V, as c_k(−V) = conj c_k(V) has them; the FMUs'
# Catmull–Rom (central slopes, through V = 0) reproduces both exactly below the last interval
A_MS = np.array([3e-9, 2e-9 - 1e-9j, -4e-10 + 7e-10j, 1e-10j, 0, 0, 0, 0, 5e-11])


def _coefficients(V):
    return A_MS.real * V * V + 1j * A_MS.imag * V


def _quadratic_table():
    c = np.array([_coefficients(V) for V in MOVING_SPEEDS])
    return {"speeds": list(MOVING_SPEEDS), "re": c.real.tolist(), "im": c.imag.tolist()}


def _delta(x, V):
    """δ of the table's law at positions ``x`` (m), speed ``V`` (m/s): c(|V|) summed over
    the mirrored bay when backwards."""
    xi = (x / bayref.BAY) % 1.0
    if V < 0:
        xi = np.where(xi > 0, 1.0 - xi, 0.0)
    Vc = min(abs(V), MOVING_SPEEDS[-1])  # held beyond the table
    return np.real(np.exp(2j * np.pi * np.outer(xi, np.arange(A_MS.size))) @ _coefficients(Vc))


@pytest.fixture(scope="module")
def moving_fmus(fits, tmp_path_factory):
    out = tmp_path_factory.mktemp("bay_fmus_moving")
    docs = [_doc(fits, moving=_quadratic_table())]
    return {"native": build_bay_native(out, docs, FMU_SRC, "2.0", cross=False),
            "python": _build_bay_python(out, docs, None)}


@pytest.mark.parametrize("kind", ["native", "python"])
@pytest.mark.parametrize("kmh", [150.0, -150.0, 13.0, 400.0, -400.0])
def test_rolled_at_constant_force_the_fmu_adds_the_moving_static_load(fits, moving_fmus, kind,
                                                                      kmh, tmp_path):
    """Under F = Q the state stays at rest, so the rail under the wheel is exactly
    ``w0(ξ) + δ(ξ; V)``: the table's series, interpolated between its speeds (150 km/h lies
    between 140 and 160, 13 km/h in the first interval, where the odd imaginary parts need
    ``c(−V) = conj c(V)``), mirrored over the bay when the wheel moves backwards, held at
    the last speed beyond 300 km/h. Measured: round-off (≤ 2.2e-19 m, 1.6e-16 of w); with
    the hold dropped (the cubic extrapolated) both kinds are 7.3e-7 m off at ±400 km/h."""
    md, folder = read_model_description(str(moving_fmus[kind])), extract(
        str(moving_fmus[kind]), str(tmp_path / kind))
    trk = Bay({kind: (md, folder)}, kind)
    V, h = kmh / 3.6, 2e-4
    x = V * h * np.arange(1, 60)
    w = np.array([trk.step(h, Q, position=V * k * h, speed=V)[0] for k in range(59)])
    trk.close()
    want = fits.static_deflection((x / fits.bay) % 1) + _delta(x, V)
    assert np.abs(w - want).max() < 1e-15 * want.max()


@pytest.mark.parametrize("kind", ["native", "python"])
def test_a_change_of_speed_in_one_run_takes_the_new_speeds_coefficients(fits, moving_fmus,
                                                                        kind, tmp_path):
    """One instance rolled at 150, then −150, 13 and again 150 km/h (the FMUs keep the last
    speed's coefficients): each stretch is ``w0 + δ`` of its own speed. Measured: round-off."""
    md, folder = read_model_description(str(moving_fmus[kind])), extract(
        str(moving_fmus[kind]), str(tmp_path / kind))
    trk = Bay({kind: (md, folder)}, kind)
    h, x, err = 2e-4, 0.3, []
    for kmh in (150.0, -150.0, 13.0, 150.0):
        V = kmh / 3.6
        for _ in range(20):
            w = trk.step(h, Q, position=x, speed=V)[0]
            x += V * h
            want = fits.static_deflection(np.array([x / fits.bay % 1]))[0] + _delta(
                np.array([x]), V)[0]
            err.append(abs(w - want) / want)
    trk.close()
    assert max(err) < 1e-15, max(err)


@pytest.mark.parametrize("V", [40.0, -40.0])
def test_velocity_includes_the_moving_static_loads_convection(moving_fmus, tmp_path, V):
    """``rail_velocity`` integrated over a run at constant force and speed gives the change
    of ``w0 + δ`` (the convection (V/d) dδ/dξ), forwards and backwards (the mirrored bay:
    dδ/dξ changes sign). Measured 1.7e-5 of the change both ways (the trapezoid over the blend's
    kinks); with the sign of dδ/dξ flipped 0.41; backwards, with the mirror's sign of
    dδ/dξ dropped (the backwards run), 0.41 too."""
    md, folder = read_model_description(str(moving_fmus["native"])), extract(
        str(moving_fmus["native"]), str(tmp_path / "n"))
    trk = Bay({"native": (md, folder)}, "native")
    h, n = 1e-6, 20000
    out = np.array([trk.step(h, Q, position=V * k * h, speed=V) for k in range(n)])
    trk.close()
    w, v = out.T
    integral = np.cumsum(0.5 * h * (v[1:] + v[:-1]))
    err = np.abs(integral - (w[1:] - w[0])).max() / np.abs(w - w[0]).max()
    assert err < 1e-4, (V, err)


def test_variables_keep_the_one_wheel_names_and_references(unzipped):
    for kind in ("native", "native3", "python"):
        md = unzipped[kind][0]
        vr = {v.name: v.valueReference for v in md.modelVariables}
        for row in VARIABLES:
            assert vr[row[1]] == row[0], (kind, row[1])
        assert vr["load_filter_frequency"] == 13
        assert (vr["wheel_position"], vr["wheel_speed"], vr["bay"], vr["support"],
                vr["beam"]) == (15, 16, 17, 18, 19)
        assert vr.get("time") == (14 if kind == "native3" else None)
        names = {v.name for v in md.modelVariables}
        assert {r[1] for r in bay_variables()} <= names


def test_bay_fmus_are_never_taken_for_continuous_ones(fmus, tmp_path):
    for path in fmus.values():
        assert _fmu_identity(path) is None  # the staleness/identity checks skip them
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            md = z.read("modelDescription.xml").decode()
        assert "support=discrete" in md or "support" in md
        target = tmp_path / path.name
        shutil.copy(path, target)
        from railtrack.errors import ParameterError
        from railtrack.track.parameters import load_parameters
        with pytest.raises(ParameterError, match="not an FMU built by railtrack"):
            ensure_fmu(load_parameters(None), target)
        assert any(n.endswith("identity.json") for n in names)
    assert {p.stem for p in fmus.values()} == {BAY2_NAME, BAY3_NAME, BAY_PY_NAME}


@pytest.mark.parametrize("kind", ["native", "native3", "python"])
def test_fmpy_validate_finds_no_problem(fmus, kind):
    from fmpy.validation import validate_fmu
    assert validate_fmu(str(fmus[kind])) == []


@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("start,needle", [
    (["static_load", "90000"], "static_load = 90000 N is outside"),
    (["load_filter_frequency", "1"], "supports only 0"),
    (["pad", "granite"], "unknown pad 'granite'"),
    (["wheel_position", "nan"], "wheel_position must be finite")])
def test_bad_start_values_fail_fmpy_simulate(fmus, kind, start, needle):
    res = fmpy_simulate(fmus[kind], "--start-values", *start)
    assert res.returncode != 0
    assert needle in res.stdout + res.stderr, res.stdout + res.stderr


@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("what,needle", [("nan_position", "wheel_position input"),
                                         ("gap", "does not start where")])
def test_refused_step_is_a_discard_and_the_instance_goes_on(unzipped, capfd, kind, what,
                                                            needle):
    s, ref = Bay(unzipped, kind, logging=True), Bay(unzipped, kind)
    s.step(1e-4, Q + 2e3, position=0.01, speed=20.0), ref.step(1e-4, Q + 2e3, position=0.01,
                                                             speed=20.0)
    s.set("wheel_position", np.nan if what == "nan_position" else 0.012)
    with pytest.raises(Exception, match="status 2"):
        s.fmu.doStep(s.t + (1e-3 if what == "gap" else 0.0), 1e-4)
    assert needle in "".join(capfd.readouterr())  # the reason is logged
    assert s.step(1e-4, Q, position=0.012, speed=20.0) == ref.step(1e-4, Q, position=0.012,
                                                                   speed=20.0)
    s.close(), ref.close()


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_state_round_trip_and_fixed_parameters(unzipped, kind):
    trk = Bay(unzipped, kind)
    get, ser, deser, put = trk.state_api()
    trk.step(1e-4, Q + 1e3, position=0.1, speed=30.0)
    blob = ser(get())
    a = [trk.step(1e-4, Q - 2e3, position=0.103, speed=30.0) for _ in range(5)]
    trk.t = 1e-4
    put(deser(blob))
    b = [trk.step(1e-4, Q - 2e3, position=0.103, speed=30.0) for _ in range(5)]
    assert a == b
    with pytest.raises(Exception):
        trk.set("static_load", 90e3)
    assert trk.get("static_load") == [Q]
    trk.close()


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed")
@pytest.mark.parametrize("kind,mode", [("native", "life"), ("native", "cycles"),
                                       ("native3", "life")])
def test_valgrind_finds_no_error_and_no_leak(unzipped, host, kind, mode):
    args = ("life",) if mode == "life" else ("cycles", 20)
    res = run_host(host, unzipped, kind, "medium", *args, tool=(
        "valgrind", "--error-exitcode=9", "--leak-check=full", "-q"))
    assert res.returncode == 0, res.stderr[-3000:]


def test_c_host_steps_like_fmpy(unzipped, host, tmp_path):
    rng = np.random.default_rng(3)
    h = rng.uniform(5e-6, 2e-4, 300)
    F = Q + rng.normal(0, 5e3, 300)
    steps = write_steps(tmp_path / "steps.txt", h, F)
    res = run_host(host, unzipped, "native", "medium", "run", steps, tmp_path / "out.txt")
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(tmp_path / "out.txt")
    trk = Bay(unzipped, "native")
    want = [trk.step(a, b)[0] for a, b in zip(h, F)]
    trk.close()
    assert np.abs(got - want).max() <= 1e-15 * np.abs(want).max()


# --- the parameter set's own bay fits (models/bay_fits), when stored ------------------------

def _stored(pad, beam):
    from railtrack.errors import StaleFitError
    from railtrack.statespace.bayfiles import read_bay_fits
    from railtrack.track.parameters import load_parameters
    p = load_parameters(None)
    try:
        return p, read_bay_fits(p, pad, beam)
    except StaleFitError as exc:
        pytest.skip(f"no current stored bay fit: {exc}")


@pytest.mark.parametrize("beam", ["euler-bernoulli", "timoshenko"])
@pytest.mark.parametrize("pad", ["soft", "medium", "stiff"])
def test_fmu_of_the_stored_fit_is_the_discrete_receptance_and_statics(tmp_path, pad, beam):
    """Model exchange held at ξ against railtrack's discrete-support receptance (causal,
    Floquet-closed infinite track) and statics at that ξ, 20-2500 Hz."""
    import warnings
    from railtrack.frequency.discrete import discrete_receptance
    from railtrack.track.discrete_equilibrium import discrete_equilibrium
    p, doc = _stored(pad, beam)
    path = build_bay_native(tmp_path, [doc], FMU_SRC, "2.0")
    unz = {"native": (read_model_description(str(path)), extract(str(path)))}
    f = np.geomspace(20, 2500, 300)
    f_pp = doc["pinned_pinned_frequency"]
    f = f[np.abs(f / f_pp - 1) > PP_EXCLUSION]
    # rolled slowly (1 m/s, F = Q) over one bay: w0 of the discrete equilibrium where it is
    trk, h, V, d = Bay(unz, "native", {"pad": pad}), 1e-4, 1.0, doc["bay"]
    n = int(round(d / (V * h)))
    w = np.array([trk.step(h, p.load, position=V * k * h, speed=V)[0] for k in range(n)])
    trk.close()
    for xi in (0.1, 0.25, 0.5):
        k = int(round(xi * d / (V * h))) - 1  # the step ending at ξ d
        ref = discrete_equilibrium(p, pad, p.load, (k + 1) * V * h / d, beam).w0[0]
        assert abs(w[k] / ref - 1) < 0.01  # measured at most 9.4e-5 (medium Timoshenko)
    worst = 0.0
    for xi in (0.0, 0.1, 0.25, 0.5):
        if any(abs(xi - s) < 0.002 for s in doc.get("switches", ())):
            continue  # the blend passes a support branch switch there
        A, B, C, D, w0 = probe(unz, xi * doc["bay"])
        alpha = np.array([C @ np.linalg.solve(2j * np.pi * fk * np.eye(A.shape[0]) - A, B)
                          for fk in f])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # EB above its 1500 Hz validity: still the model
            ref = discrete_receptance(p, pad, f, bay_position=xi, beam=beam,
                                      damping="causal").alpha
        worst = max(worst, np.abs(alpha / ref - 1).max())
        eq = discrete_equilibrium(p, pad, p.load, xi, beam)
        assert abs(w0 / eq.w0[0] - 1) < 1e-3  # measured at most 9.4e-5
    # measured: EB 0.88 / 0.72 / 0.85 %, Timoshenko 0.87 / 0.77 / 0.85 % (soft / medium / stiff)
    assert worst < 0.02, worst


def test_model_exchange_fmi3_equals_fmi2(unzipped):
    """Random states, force, position and speed: the FMI 3.0 derivatives and outputs are
    the FMI 2.0 ones, exactly (the FMI 2.0 model exchange is checked against the closed
    forms above)."""
    from fmpy.fmi3 import FMU3Model
    rng = np.random.default_rng(5)
    md2, f2 = unzipped["native"]
    md3, f3 = unzipped["native3"]
    n = md2.numberOfContinuousStates
    m2 = FMU2Model(guid=md2.guid, unzipDirectory=f2,
                   modelIdentifier=md2.modelExchange.modelIdentifier, instanceName="a")
    m2.instantiate()
    m2.setupExperiment(startTime=0.0)
    m2.enterInitializationMode()
    m2.exitInitializationMode()
    m2.enterContinuousTimeMode()
    m3 = FMU3Model(guid=md3.guid, unzipDirectory=f3,
                   modelIdentifier=md3.modelExchange.modelIdentifier, instanceName="b")
    m3.instantiate()
    m3.enterInitializationMode()
    m3.exitInitializationMode()
    m3.enterContinuousTimeMode()
    for _ in range(5):
        x = rng.normal(0, 1e-6, n)
        u = [Q + rng.normal(0, 5e3), rng.uniform(0, 3), rng.uniform(0, 80)]
        out = []
        for m, setf, getf, der in ((m2, m2.setReal, m2.getReal, m2.getDerivatives),
                                   (m3, m3.setFloat64, m3.getFloat64,
                                    m3.getContinuousStateDerivatives)):
            m.setContinuousStates((c_double * n)(*x), n)
            setf([0, 15, 16], u)
            dx = (c_double * n)()
            der(dx, n)
            out.append(list(dx) + list(getf([1, 2])))
        assert out[0] == out[1]
    for m in (m2, m3):
        m.terminate()
        m.freeInstance()
