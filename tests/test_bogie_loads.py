"""Multi-port FMUs at any common wheel load (issue 23 items 1 and 4): the bogie's load-grid
MIMO fits against the analytical receptance matrix and the finite-difference nonlinear beam
at dense loads, passive at every load; the PythonFMU and the native FMU at 50 kN and midway
between two grid loads through fmpy against the analytical matrix; the served range and its
refusals.

Second methods: the finite-difference beam under N loads (``reference.py``), the exact
matrix passivity test at every checked load, the receptance matrix of the
piecewise-homogeneous track (``bogie_receptance``, itself checked against transfer matrices
in ``test_multiwheel.py``).
"""
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from railtrack.fmu.build import build_fmus
from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance, wheel_positions
from railtrack.statespace.bogieloadfits import (BogieLoadFits, bogie_dense_check,
                                                read_bogie_load_fits)
from fmu_driver import host  # noqa: F401 (fixture: the C host)
from reference import fd_equilibrium_line, fd_wheel_deflections

W0_TOL = 1e-6  # measured 6.5e-8 at 50 kN, 1.9e-7 midway (the Hermite static curve)
X = wheel_positions(2, 2.5)  # the layout whose load grid is stored in models/load_fits
PAD = "medium"


@pytest.fixture(scope="module")
def doc(params):
    return read_bogie_load_fits(params, X)


@pytest.fixture(scope="module")
def fits(doc):
    return BogieLoadFits.from_document(doc)


def test_range_and_grid(params, doc, fits):
    lo, hi = fits.load_range
    assert lo == 20e3 and hi > 140e3
    assert params.load in fits.loads  # the stored 100 kN fit is a grid model
    # the transitions are loads where the zone layout changes
    for t in doc["transition_loads"]:
        below = bogie_equilibrium_of(params, PAD, X, load=t - 5.0).zone_ids
        above = bogie_equilibrium_of(params, PAD, X, load=t + 5.0).zone_ids
        assert below != above, t


def test_blend_at_dense_loads_matches_the_matrix_and_is_passive(params, fits):
    """Every 1.5 kN over the range plus loads 10 N-3 kN above each layout change (where the
    receptance moves fastest): within 1 % of the largest entry over 6-700 Hz (the issue's
    must; its goal 0.5 % holds at all but the loads within 1 N above the inner zones'
    onset, 0.51 % there in the stored record), static deflections within 0.1 %, passive by
    the exact test, stable."""
    lo, hi = fits.load_range
    loads = np.concatenate([np.arange(lo, hi, 1500.0), [hi],
                            *[t + np.geomspace(10.0, 3000.0, 6) for t in fits.transitions]])
    rec = bogie_dense_check(params, fits, np.unique(loads))
    assert len(rec["unresolved"]) == 0
    print(f"bogie load fits at {rec['n_loads']} loads: max error "
          f"{rec['worst_rel_error_6_700']:.2e}, static {rec['worst_static_rel_error']:.1e}, "
          f"min margin {rec['min_passivity_margin']:.4f}")
    assert rec["worst_rel_error_6_700"] <= 0.01
    assert rec["worst_static_rel_error"] <= 2e-5  # measured 4.4e-6 (the issue: 0.1 %)
    assert rec["all_passive"] and rec["all_stable"]


@pytest.mark.parametrize("load", [30e3, 50e3, 80e3])
def test_static_deflection_against_the_finite_difference_beam(params, fits, load):
    """Per-wheel w0 of the grid's static curves at common loads between grid loads against
    the finite-difference nonlinear beam under the two loads."""
    law = params.variant(PAD).law
    k1, k2, k3 = law.slopes

    def q(w):
        return law.load(w), np.where(w < law.w12, k1, np.where(w < law.w23, k2, k3))

    x, w = fd_equilibrium_line(q, params.EI, X, [load, load])
    ref = np.interp(X, x, w)
    got = fits.static_deflection(load)
    err = np.max(np.abs(got / ref - 1))
    print(f"{load:g} N: w0 {got} vs FD {ref}: {err:.1e}")
    assert err <= 5e-6  # measured 1.3e-6 to 1.5e-6 (the FD beam's own discretisation)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("bogie_loads"), positions=X)


def _slave(path, load):
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bogie")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.setReal([vr["static_load"]], [load])
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, vr, md


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_every_kind_serves_the_range(fmus, fits, kind):
    md = read_model_description(str(fmus[kind]))
    sl = next(v for v in md.modelVariables if v.name == "static_load")
    assert (float(sl.min), float(sl.max)) == fits.load_range
    assert fmus[kind].stat().st_size <= 5e6


def _midway(fits, load):
    """The load midway between the two grid loads around ``load`` (N): where the blend of
    two grid models is the farthest from both."""
    g = np.asarray(fits.loads, dtype=float)
    i = np.searchsorted(g, load)
    return 0.5 * (g[i - 1] + g[i])


@pytest.mark.parametrize("where", ["50kN", "midway"])
@pytest.mark.parametrize("kind", ["python", "native"])
def test_fmu_at_50kN_matches_the_receptance_matrix(fmus, params, fits, kind, where):
    """A bogie at 50 kN (an empty wagon's wheels: no rebuild), and midway between the grid
    loads around it: point and transfer receptance through fmpy, one port driven
    harmonically, within 0.5 % (the issue's goal) of the largest entry of the analytical
    matrix at that load (measured 1.27e-3 at 50 kN, 1.84e-3 midway); static deflections
    against the equilibrium (:data:`W0_TOL`)."""
    from test_multiport_fmu import _harmonic
    load = 50e3 if where == "50kN" else _midway(fits, 50e3)
    freqs = np.array([6.0, 40.0, 110.0, 300.0, 700.0])
    eq = bogie_equilibrium_of(params, PAD, X, load=load)
    alpha = bogie_receptance(params, PAD, freqs, X, "causal", equilibrium=eq).alpha
    s, vr, _ = _slave(fmus[kind], load)
    w0 = s.getReal([vr["static_deflection[1]"], vr["static_deflection[2]"]])
    w0_err = np.max(np.abs(np.array(w0) / eq.w0 - 1))
    worst = 0.0
    for i, f in enumerate(freqs):
        for port in (0, 1):
            s.reset()
            s.setupExperiment(startTime=0.0)
            s.setReal([vr["static_load"]], [load])
            s.enterInitializationMode()
            s.exitInitializationMode()
            got = _harmonic(s, vr, f, port)
            err = np.abs(got - alpha[i][:, port]) / np.abs(alpha[i]).max()
            worst = max(worst, err.max())
    s.terminate()
    s.freeInstance()
    print(f"{kind} bogie FMU at {load:.6g} N vs the matrix: worst {worst:.2e} of the largest "
          f"entry, w0 {w0_err:.1e}")
    assert worst <= 5e-3
    assert w0_err <= W0_TOL


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_a_load_outside_the_range_is_refused_naming_it(fmus, fits, kind, capfd):
    from railtrack.timedomain.cosim import TrackFMU
    from railtrack.errors import RailtrackError
    hi = fits.load_range[1]
    if kind == "native3":  # FMI 3.0: the model description publishes the range
        md = read_model_description(str(fmus[kind]))
        assert float(next(v for v in md.modelVariables if v.name == "static_load").max) == hi
        return
    with pytest.raises(RailtrackError, match=f"serves static_load 20000 to {hi:.6g} N, not "
                                             f"{hi + 1e3:.6g} N"):
        TrackFMU(fmus[kind], PAD, static_load=hi + 1e3)
    md = read_model_description(str(fmus[kind]))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(fmus[kind])),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bogie")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.instantiate(loggingOn=True)
    s.setupExperiment(startTime=0.0)
    s.setReal([vr["static_load"]], [hi + 1e3])
    s.enterInitializationMode()
    with pytest.raises(Exception, match="status"):
        s.exitInitializationMode()
    log = "".join(capfd.readouterr())
    assert f"static_load = {hi + 1e3!r} N is outside" in log or \
        f"static_load = {hi + 1e3:.17g} N is outside" in log, log
    assert f"allowed 20000 to {hi:.6g} N" in log, log


def test_model_exchange_states_keep_the_fixed_builds_value_references(fmus, params):
    """The multi-port native FMU's model exchange at 50 kN: the first states (the stored
    fixed fit's order) and their derivatives keep the value references of the build without
    the load grid, the added ones follow; getReal of every state and derivative reference
    is what SetContinuousStates / GetDerivatives see."""
    from ctypes import c_double
    from fmpy.fmi2 import FMU2Model
    from railtrack.statespace.fits import load_bogie_fit
    path = fmus["native"]
    md = read_model_description(str(path))
    v = {x.name: x.valueReference for x in md.modelVariables}
    n, n0 = md.numberOfContinuousStates, load_bogie_fit(params, X)["order"]
    assert n > n0
    s0 = v["modal_state[1]"]
    assert [v[f"modal_state[{i + 1}]"] for i in range(n0)] == list(range(s0, s0 + n0))
    assert [v[f"der(modal_state[{i + 1}])"] for i in range(n0)] == list(range(s0 + n0, s0 + 2 * n0))
    assert v[f"modal_state[{n0 + 1}]"] == s0 + 2 * n0
    m = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.setReal([v["static_load"]], [50e3])
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    x = np.random.default_rng(1).normal(size=n) * 1e-6
    m.setContinuousStates((c_double * n)(*x), n)
    dx = (c_double * n)()
    m.getDerivatives(dx, n)
    got_x = m.getReal([v[f"modal_state[{i + 1}]"] for i in range(n)])
    got_dx = m.getReal([v[f"der(modal_state[{i + 1}])"] for i in range(n)])
    m.terminate()
    m.freeInstance()
    assert np.array_equal(got_x, x) and np.array_equal(got_dx, np.array(dx))
    assert np.any(np.array(dx)[n0:] != 0)  # the added states are live at a non-grid load


# --- per-wheel loads static_load[j] (issue 23 item 1's goal, item 4's two wheels) ----------

UNEQUAL = (80e3, 100e3)  # the two wheels


@pytest.fixture(scope="module")
def unzipped(fmus, tmp_path_factory):
    from fmu_driver import unzip_all
    return unzip_all(fmus, tmp_path_factory, prefix="wheels")


def _wheels(unzipped, kind, loads, logging=False):
    """An initialised instance with ``static_load[j] = loads[j]``."""
    from fmu_driver import Instance
    return Instance(unzipped, kind, {f"static_load[{j + 1}]": F for j, F in enumerate(loads)},
                    name="wheels", logging=logging)


def _fd_w0(params, loads):
    """Per-wheel w0 of the finite-difference nonlinear beam under ``loads`` (N) at X."""
    return fd_wheel_deflections(params.variant(PAD).law, params.EI, X, loads)


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_two_wheels_at_80_and_100kN_static_deflections_against_the_fd_beam(
        unzipped, params, kind):
    """Two wheels at 80 and 100 kN (``static_load[1]``, ``[2]``): ``static_deflection[j]``
    against the finite-difference nonlinear beam under the two unequal loads (the issue: 0.1
    %); the common ``static_load`` stays the default of a wheel whose ``static_load[j]`` is 0,
    and each port starts at rest under its own load."""
    ref = _fd_w0(params, UNEQUAL)
    s = _wheels(unzipped, kind, UNEQUAL)
    got = np.array(s.get("static_deflection[1]", "static_deflection[2]"))
    start = s.get("contact_force[1]", "contact_force[2]", "rail_displacement[1]",
                  "rail_displacement[2]")
    s.fmu.doStep(0.0, 1e-3)  # at rest under the two loads: each port about its own load
    rest = np.array(s.get("rail_displacement[1]", "rail_displacement[2]"))
    s.close()
    assert np.max(np.abs(rest / got - 1)) <= 1e-12
    err = np.max(np.abs(got / ref - 1))
    print(f"{kind}: w0 {got} vs FD {ref}: {err:.1e}")
    assert err <= 2e-5  # measured 6.4e-6 (the FD beam's own discretisation: 1.5e-6 at equal loads)
    assert start[:2] == list(UNEQUAL) and np.allclose(start[2:], got, rtol=0, atol=0)
    s = _wheels(unzipped, kind, (0.0, UNEQUAL[0]))  # wheel 1 at static_load (100 kN)
    got = np.array(s.get("static_deflection[1]", "static_deflection[2]"))
    s.close()
    assert np.max(np.abs(got / _fd_w0(params, UNEQUAL[::-1]) - 1)) <= 2e-5


def test_per_wheel_static_deflections_over_the_allowed_spread(unzipped, params):
    """The per-wheel static rule at mean loads over the range and spreads up to the ±25 %
    limit (PythonFMU; the native FMUs compute the same, checked at 80/100 kN above) against
    the multi-wheel equilibrium under the unequal loads (the exact piecewise-affine beam,
    checked against the finite-difference beam in test_multiwheel.py)."""
    from railtrack.errors import ConvergenceError, ParameterError
    from railtrack.frequency.multiwheel import solve_bogie_equilibrium
    v = params.variant(PAD)
    s = _wheels(unzipped, "python", UNEQUAL)
    worst, rows, skipped, beyond = {}, 0, 0, []
    for mean in np.linspace(27e3, 120e3, 12):
        for a in (-0.25, -0.1, 0.1, 0.25):
            loads = (mean * (1 + a), mean * (1 - a))
            try:
                ref = solve_bogie_equilibrium(v.law, params.EI, X, loads,
                                              w_limit=v.w_limit).w0
            except ConvergenceError:  # a zone under 5 mm: no reference there
                skipped += 1
                continue
            except ParameterError:  # beyond the pad's limit: the FMU refuses it (below)
                beyond.append(loads)
                continue
            s.fmu.reset()
            s.fmu.setupExperiment(startTime=0.0)
            s.set("static_load[1]", loads[0])
            s.set("static_load[2]", loads[1])
            s.initialise()
            got = np.array(s.get("static_deflection[1]", "static_deflection[2]"))
            err = float(np.max(np.abs(got / ref - 1)))
            worst[abs(a)] = max(worst.get(abs(a), 0.0), err)
            rows += 1
    s.close()
    for loads in beyond:
        with pytest.raises(Exception):
            _wheels(unzipped, "python", loads)
    print(f"per-wheel w0 at {rows} load pairs ({skipped} without reference, {len(beyond)} "
          "beyond the pad's limit, refused): worst "
          + ", ".join(f"±{100 * a:g} %: {e:.1e}" for a, e in sorted(worst.items())))
    assert rows >= 40
    assert worst[0.1] <= 5e-4 and worst[0.25] <= 4e-3  # measured 1.6e-4, 1.7e-3


@pytest.mark.parametrize("kind", ["python", "native"])
def test_fmu_at_80_and_100kN_against_the_unequal_load_matrix(unzipped, params, fits, kind):
    """Per-wheel loads 80 and 100 kN through fmpy, each port driven harmonically: the
    dynamics are the common-load model at the mean (90 kN; equal to the FMU at a common 90
    kN to 1e-9 of the largest entry), so the point and transfer receptance differ from the
    analytical matrix under the unequal loads by what the mean-load matrix does (computed
    here from the analytical matrices) plus the fit's own error (0.5 %)."""
    from test_multiport_fmu import _harmonic
    from railtrack.frequency.multiwheel import solve_bogie_equilibrium
    v = params.variant(PAD)
    freqs = np.array([6.0, 40.0, 110.0, 300.0, 700.0])
    mean = float(np.mean(UNEQUAL))
    exact = bogie_receptance(params, PAD, freqs, X, "causal", equilibrium=solve_bogie_equilibrium(
        v.law, params.EI, X, UNEQUAL, w_limit=v.w_limit)).alpha
    at_mean = bogie_receptance(params, PAD, freqs, X, "causal",
                               load=mean).alpha
    scale = np.abs(exact).max(axis=(1, 2))
    method = float(np.max(np.abs(at_mean - exact).max(axis=(1, 2)) / scale))
    resp = {}
    for loads in (UNEQUAL, (mean, mean)):
        s = _wheels(unzipped, kind, loads)
        H = np.empty((freqs.size, 2, 2), dtype=complex)
        for i, f in enumerate(freqs):
            for port in (0, 1):
                s.fmu.reset()
                s.fmu.setupExperiment(startTime=0.0)
                s.set("static_load[1]", loads[0])
                s.set("static_load[2]", loads[1])
                s.initialise()
                H[i, :, port] = _harmonic(s.fmu, s.vr, f, port, loads=loads)
        s.close()
        resp[loads] = H
    got = resp[UNEQUAL]
    err = float(np.max(np.abs(got - exact).max(axis=(1, 2)) / scale))
    same = float(np.max(np.abs(got - resp[(mean, mean)]).max(axis=(1, 2)) / scale))
    print(f"{kind} at {UNEQUAL} N: {err:.2e} of the largest entry of the unequal-load matrix "
          f"(mean-load matrix: {method:.2e}); against the FMU at a common {mean:g} N: "
          f"{same:.1e}")
    assert same <= 1e-9
    assert err <= method + 5e-3


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_per_wheel_loads_beyond_the_spread_are_refused_naming_the_limit(unzipped, kind, capfd):
    """Loads more than 25 % from their mean (55 and 100 kN: 29 %) fail exit-initialisation,
    the log naming the wheel and the limit; 60 and 100 kN (25 %) are served."""
    _wheels(unzipped, kind, (60e3, 100e3), logging=True).close()
    log = "".join(capfd.readouterr())  # served, saying what the dynamics are
    assert "the dynamic model is the common-load one at their mean 80000 N" in log, log
    with pytest.raises(Exception):
        _wheels(unzipped, kind, (55e3, 100e3), logging=True)
    log = "".join(capfd.readouterr())
    assert "static_load[1] = 55000 N differs from the wheels' mean load 77500 N" in log, log
    assert "25 % of their mean (allowed 58125 to 96875 N)" in log, log


def test_model_exchange_at_per_wheel_loads_is_the_mean_load_model_about_each_load(fmus):
    """The multi-port native FMU in model exchange at 80/100 kN: at rest under the two loads
    the derivatives vanish and the outputs are the per-wheel static deflections; a force
    step on port 1 gives the derivatives of the FMU at a common 90 kN under the same step
    (each port linearised about its own load, the mean-load dynamics)."""
    from ctypes import c_double
    from fmpy.fmi2 import FMU2Model
    path = fmus["native"]
    md = read_model_description(str(path))
    v = {x.name: x.valueReference for x in md.modelVariables}
    n = md.numberOfContinuousStates
    folder = extract(str(path))

    def derivatives(loads, forces):
        m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
        m.instantiate()
        m.setupExperiment(startTime=0.0)
        m.setReal([v["static_load[1]"], v["static_load[2]"]], list(loads))
        m.enterInitializationMode()
        m.exitInitializationMode()
        m.enterContinuousTimeMode()
        m.setReal([v["contact_force[1]"], v["contact_force[2]"]], list(forces))
        m.setContinuousStates((c_double * n)(*np.zeros(n)), n)
        dx = (c_double * n)()
        m.getDerivatives(dx, n)
        out = m.getReal([v["rail_displacement[1]"], v["rail_displacement[2]"],
                         v["static_deflection[1]"], v["static_deflection[2]"]])
        m.terminate()
        m.freeInstance()
        return np.array(dx), np.array(out)

    dx, out = derivatives(UNEQUAL, UNEQUAL)
    assert np.all(dx == 0) and np.array_equal(out[:2], out[2:])
    step = 500.0
    dx, _ = derivatives(UNEQUAL, (UNEQUAL[0] + step, UNEQUAL[1]))
    mean = float(np.mean(UNEQUAL))
    ref, _ = derivatives((mean, mean), (mean + step, mean))
    assert np.any(ref != 0) and np.max(np.abs(dx - ref)) <= 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("kind", ["python", "native", "native3"])
def test_each_wheel_follows_its_own_load_with_the_load_filter(unzipped, params, kind):
    """Load following in the multi-port FMUs (``load_filter_frequency`` = 2 Hz): wheel
    1 ramps 50 → 40 kN over 4 s while wheel 2 stays at 45 kN, through the force inputs
    (the Taylor cubic of the ramp, h = 2 ms); each ``rail_displacement[j]`` against the
    multi-wheel equilibrium under the two loads of that instant (the exact piecewise-affine
    beam), at 12 instants; with the filter at 0 the FMU stays at the start loads' state."""
    from railtrack.frequency.multiwheel import solve_bogie_equilibrium
    v = params.variant(PAD)
    h, T, n = 2e-3, 4.0, 2500  # 5 s: the ramp and 1 s held

    def load(t):
        return np.array([50e3 - 10e3 * min(t / T, 1.0), 45e3]), \
            np.array([-10e3 / T if t < T else 0.0, 0.0])

    runs = {}
    for f_filter in (2.0, 0.0):
        from fmu_driver import Instance
        s = Instance(unzipped, kind, {"static_load[1]": 50e3, "static_load[2]": 45e3,
                                      "load_filter_frequency": f_filter})
        names = [f"{k}[{j}]" for k in ("contact_force", "contact_force_rate") for j in (1, 2)]
        out, t = [], 0.0
        for k in range(n):
            F, dF = load(t)
            for name, value in zip(names, [*F, *dF]):
                s.set(name, value)
            s.fmu.doStep(t, h)
            t += h
            out.append(s.get("rail_displacement[1]", "rail_displacement[2]"))
        s.close()
        runs[f_filter] = np.array(out)
    times = (np.arange(n) + 1) * h
    pick = np.linspace(n // 12, n - 1, 12).astype(int)
    worst = 0.0
    for k in pick:
        ref = solve_bogie_equilibrium(v.law, params.EI, X, load(times[k])[0],
                                      w_limit=v.w_limit).w0
        worst = max(worst, float(np.max(np.abs(runs[2.0][k] / ref - 1))))
    end = solve_bogie_equilibrium(v.law, params.EI, X, load(T)[0], w_limit=v.w_limit).w0
    frozen = float(np.max(np.abs(runs[0.0][-1] / end - 1)))
    print(f"{kind}: bogie load following 2 Hz: worst {worst:.2e} against the equilibrium at 12 "
          f"instants; without the filter {frozen:.2e} off at the end")
    assert worst <= 1e-3  # measured 3.0e-4
    assert frozen > 10 * worst  # the fixed-load model does not follow (5.9e-3)


def test_load_following_keeps_the_mean_load_dynamics(unzipped):
    """With the filter on (2 Hz) at held per-wheel loads of 80 and 100 kN, a 110 Hz force at
    port 1 gives the point and transfer response of the fixed-load model at those loads
    (the filter passes (2/110)² of it): within 1e-3 of the larger response."""
    from fmu_driver import Instance
    from test_multiport_fmu import _harmonic
    H = {}
    for f_filter in (2.0, 0.0):
        s = Instance(unzipped, "python", {"static_load[1]": UNEQUAL[0],
                                          "static_load[2]": UNEQUAL[1],
                                          "load_filter_frequency": f_filter})
        H[f_filter] = _harmonic(s.fmu, s.vr, 110.0, 0, loads=UNEQUAL)
        s.close()
    err = float(np.max(np.abs(H[2.0] - H[0.0])) / np.max(np.abs(H[0.0])))
    print(f"110 Hz with and without the load filter: {err:.1e}")
    assert err <= 1e-3


def _scheduled_run(unzipped, kind, h, n, cubic):
    """``rail_displacement[j]``, ``rail_velocity[j]`` (n, 4) of a 2 Hz load-following run
    from 50/45 kN: wheel 1 ramps down 2.5 kN/s plus a 30 Hz force of 2 kN, wheel 2 a 17 Hz
    force of 1 kN, passed as Taylor cubics (``cubic``) or held over each step."""
    from fmu_driver import Instance
    s = Instance(unzipped, kind, {"static_load[1]": 50e3, "static_load[2]": 45e3,
                                  "load_filter_frequency": 2.0})
    w1, w2 = 2 * np.pi * 30.0, 2 * np.pi * 17.0
    out = []
    for k in range(n):
        t = k * h
        F = [50e3 - 2.5e3 * t + 2e3 * np.sin(w1 * t), 45e3 + 1e3 * np.sin(w2 * t)]
        rates = [[-2.5e3 + 2e3 * w1 * np.cos(w1 * t), 1e3 * w2 * np.cos(w2 * t)],
                 [-2e3 * w1 ** 2 * np.sin(w1 * t), -1e3 * w2 ** 2 * np.sin(w2 * t)],
                 [-2e3 * w1 ** 3 * np.cos(w1 * t), -1e3 * w2 ** 3 * np.cos(w2 * t)]]
        s.set("contact_force[1]", F[0])
        s.set("contact_force[2]", F[1])
        for r, stem in enumerate(("contact_force_rate", "contact_force_rate2",
                                  "contact_force_rate3")):
            for j in (0, 1):
                s.set(f"{stem}[{j + 1}]", rates[r][j] if cubic else 0.0)
        s.fmu.doStep(t, h)
        out.append(s.get("rail_displacement[1]", "rail_displacement[2]", "rail_velocity[1]",
                         "rail_velocity[2]"))
    s.close()
    return np.array(out)


@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("h, cubic", [(2e-4, True), (0.03, True), (2e-4, False)],
                         ids=["cubic-series", "cubic-closed-form", "held"])
def test_native_load_following_is_the_python_fmus_model(unzipped, kind, h, cubic):
    """The native multi-port load-following step (closed-form phi functions, C) against
    the PythonFMU's (the matrix exponential of filters, grid models and input polynomial):
    both wheels' displacement and velocity over 0.6 s under ramps plus 17/30 Hz forces,
    within 5e-11 of each column's largest dynamic value. The three paths of the C step: the
    Taylor series of F - Fm (wc h = 0.0025), the closed form (wc h = 0.38) and a held
    force."""
    n = int(round(0.6 / h))
    ref = _scheduled_run(unzipped, "python", h, n, cubic)
    got = _scheduled_run(unzipped, kind, h, n, cubic)
    scale = np.max(np.abs(ref - ref[0]), axis=0)
    err = float(np.max(np.abs(got - ref) / scale))
    print(f"{kind} h = {h:g} cubic={cubic}: native - python {err:.1e} of the largest value")
    assert np.all(scale > 0) and err <= 5e-11  # measured 6.7e-12 (h = 0.03 s), 5e-13


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_native_multi_port_model_exchange_refuses_the_load_filter_naming_it(unzipped, kind,
                                                                           capfd):
    """The native multi-port FMUs publish ``load_filter_frequency`` at the PythonFMU's value
    reference; their model exchange serves 0 only: 2 Hz fails exit-initialisation there,
    the log saying so (co-simulation follows the loads: above)."""
    from fmpy.fmi2 import FMU2Model
    from fmpy.fmi3 import FMU3Model
    md, folder = unzipped[kind]
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert vr["load_filter_frequency"] == {v.name: v.valueReference for v in
                                           unzipped["python"][0].modelVariables}[
        "load_filter_frequency"]
    v3 = kind == "native3"
    m = (FMU3Model if v3 else FMU2Model)(
        guid=md.guid, unzipDirectory=folder, modelIdentifier=md.modelExchange.modelIdentifier,
        instanceName="me")
    m.instantiate(loggingOn=True)
    if v3:
        m.setFloat64([vr["load_filter_frequency"]], [2.0])
        m.enterInitializationMode(startTime=0.0)
    else:
        m.setupExperiment(startTime=0.0)
        m.setReal([vr["load_filter_frequency"]], [2.0])
        m.enterInitializationMode()
    with pytest.raises(Exception):
        m.exitInitializationMode()
    m.freeInstance()
    log = "".join(capfd.readouterr())
    assert "load_filter_frequency = 2 Hz: model exchange supports only 0" in log, log
    assert "(every multi-port build)" in log, log


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
@pytest.mark.parametrize("kind", ["native", "native3"])
def test_valgrind_clean_load_following_with_several_wheels(unzipped, host, kind):
    """The multi-port native FMU's load-following step (2 Hz, every grid fit's blocks, two
    filters) through the C host's life cycle (steps, FMU state round trip, refusals, reset)
    under valgrind: no error, no leak."""
    from fmu_driver import run_host
    vr = {v.name: v.valueReference for v in unzipped[kind][0].modelVariables}
    res = run_host(host, unzipped, kind, f"{PAD}@50000@2@{vr['load_filter_frequency']}",
                   "life", tool=["valgrind", "--error-exitcode=3", "--leak-check=full",
                                 "--errors-for-leak-kinds=definite,indirect,possible"])
    assert res.returncode == 0 and "life ok" in res.stdout, res.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in res.stderr
