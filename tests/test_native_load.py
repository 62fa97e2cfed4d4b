"""The native (C) FMUs at any static load (issue 11; the interface of LOADFMU.md).

Model exchange is probed as a linear system (states set to unit vectors, the input to a unit
step: A, B, C, D read back from derivatives and outputs) and its frequency response checked
against the analytical causal receptance at that load, its exact passivity, its static
deflection against the equilibrium; co-simulation against the exact zero-order hold of the
blended model (model exchange under CVode at a non-grid load: test_native_fmu); the
load-scheduled co-simulation
(load_filter_frequency > 0) against the nonlinear static curve of ``railtrack equilibrium
--load``, against :func:`railtrack.statespace.scheduled.simulate_scheduled`, and against the receptance
for fast force components. Out-of-range loads and filters are refused with the range named.
"""
import json
import shutil
import subprocess
import sys
import zipfile
from ctypes import c_double

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from scipy.linalg import expm

from railtrack.cli import main as cli_main
from railtrack.track.equilibrium import solve_equilibrium
from railtrack.fmu.build import build_fmus
from railtrack.statespace.loadfits import LoadFits, read_load_fits, transition_loads
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.scheduled import simulate_scheduled
from railtrack.statespace.siso import StateSpace, passivity
# the fixtures unzipped (of this module's fmus) and host, the fmpy driver and the C host
from fmu_driver import Slave, host, run_host, unzipped  # noqa: F401

PADS = ("soft", "medium", "stiff")
F_CHECK = np.geomspace(6.0, 700.0, 240)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("native_load")
    return build_fmus(out, kinds=("native", "native3"))


@pytest.fixture(scope="module")
def lfits(params):
    return {pad: LoadFits.from_document(read_load_fits(params, pad)) for pad in PADS}


def causal(params, pad, F, f=F_CHECK):
    """Reference: the analytical causal receptance at the equilibrium under ``F``, and w0."""
    v = params.variant(pad)
    eq = solve_equilibrium(v.law, params.EI, F, w_limit=v.w_limit)
    return rail_receptance(params, pad, f, "causal", equilibrium=eq).alpha, eq.w0


def cli_w0(pad, F, capsys):
    """``railtrack equilibrium --pad PAD --load F --json``: w0 (m)."""
    assert cli_main(["equilibrium", "--pad", pad, "--load", repr(float(F)), "--json"]) == 0
    return json.loads(capsys.readouterr().out)["w0"]


def probe(unzipped, pad, load):
    """A, B, C, D, fit_order and static_deflection of the ME FMU at ``load``, read back."""
    md, folder = unzipped["native"]
    m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="probe")
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.setString([3], [pad])
    m.setReal([4], [load])
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    n = md.numberOfContinuousStates
    order = m.getInteger([8])[0]
    w0 = m.getReal([5])[0]
    rest = m.getReal([1])[0]

    def at(x, force):
        m.setContinuousStates((c_double * n)(*x), n)
        m.setReal([0], [force])
        dx = (c_double * n)()
        m.getDerivatives(dx, n)
        w, v = m.getReal([1, 2])
        return np.array(dx), w - w0, v

    A, C = np.empty((n, n)), np.empty(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        A[:, i], C[i], _ = at(e, load)
    B, D, _ = at(np.zeros(n), load + 1.0)  # a unit force step: B, and D = 0 exactly
    m.terminate()
    m.freeInstance()
    # the states beyond the blend's order are idle: no dynamics, no input, no output
    assert not A[order:].any() and not A[:, order:].any() and not B[order:].any()
    assert not C[order:].any()
    return A[:order, :order], B[:order], C[:order], D, order, w0, rest


def probe_loads(params, pad, doc_max):
    """~40 loads: the ends, just below and above each transition load, and between grid
    loads."""
    lo, hi = 20e3, doc_max
    t = [x for x in transition_loads(params, pad) if lo < x < hi]
    loads = [lo, lo + 1.0, hi - 1.0, hi] + [x + d for x in t for d in (-1.0, 0.05, 1.0, 300.0)]
    loads += list(np.linspace(lo, hi, 30)[1:-1] + 123.4)  # not grid loads
    return sorted(set(loads))


# ---- items 1-3: any static load, fixed ------------------------------------------------

@pytest.mark.parametrize("pad", PADS)
def test_model_exchange_probe_is_the_causal_receptance_passive_and_stable(
        params, unzipped, lfits, pad):
    loads = probe_loads(params, pad, lfits[pad].load_range[1])
    assert len(loads) >= 36
    worst, worst_static, margins = (0.0, None), 0.0, []
    w = 2 * np.pi * F_CHECK
    for F in loads:
        A, B, C, D, order, w0, rest = probe(unzipped, pad, F)
        alpha, w0_eq = causal(params, pad, F)
        H = np.array([C @ np.linalg.solve(1j * wk * np.eye(order) - A, B) for wk in w]) + D
        err = np.max(np.abs(H / alpha - 1))
        if err > worst[0]:
            worst = (err, F)
        assert np.all(np.linalg.eigvals(A).real < 0), F
        chk = passivity(StateSpace(A, B, C, D))
        assert chk.passive, (F, chk.violations)
        margins.append(chk.margin)
        assert rest == w0  # at rest in equilibrium: the output is the static deflection
        worst_static = max(worst_static, abs(w0 / w0_eq - 1))
        j, lam = lfits[pad].weights(F)
        blend = lfits[pad].models[j].order + (lfits[pad].models[j + 1].order
                                              if 0 < lam < 1 else 0)
        assert order == blend, (F, order, blend)
    assert worst[0] <= 0.005, f"max |H/alpha - 1| = {worst[0]:.3%} at {worst[1]:.1f} N"
    # measured 0.39 / 0.38 / 0.32 % (soft / medium / stiff); static 1.9e-6 / 1.8e-6 / 3.6e-6
    assert worst_static <= 1.5e-5, f"static deflection off by {worst_static:.2e}"
    assert min(margins) > 0.0


@pytest.mark.parametrize("pad", PADS)
def test_static_deflection_is_the_equilibrium_of_the_cli(unzipped, capsys, pad):
    worst = 0.0
    for F in (20e3, 27.5e3, 33.3e3, 47e3, 61.1e3, 88.8e3, 100e3, 117e3, 139e3):
        s = Slave(unzipped, "native3", pad, start={"static_load": F})
        w0, w = s.get("static_deflection", "rail_displacement")
        assert s.get("contact_force") == [F]  # never set: starts at static_load
        s.fmu.doStep(0.0, 1e-4)
        assert s.get("rail_displacement") == [w0]  # at rest: stays in equilibrium
        s.close()
        assert w == w0
        worst = max(worst, abs(w0 / cli_w0(pad, F, capsys) - 1))
    # measured 1.2e-6 / 4.1e-7 / 7.6e-7 (the issue's bound: 0.1 %)
    assert worst <= 6e-6, f"w0 off by {worst:.2e}"


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_co_simulation_at_a_non_grid_load_is_the_exact_zoh_of_the_blend(
        unzipped, lfits, kind):
    rng = np.random.default_rng(11)
    for pad, F in (("medium", 57321.0), ("soft", 131e3), ("stiff", 36e3)):
        ss = lfits[pad].model(F)
        j, lam = lfits[pad].weights(F)
        assert 0 < lam < 1 and ss.order > lfits[pad].models[j].order  # a real blend
        s = Slave(unzipped, kind, pad, start={"static_load": F, "contact_force": F})
        x = np.zeros(ss.order)
        w0 = s.get("static_deflection")[0]
        errs, dyn = [], []
        for k in range(400):
            h = [1e-4, 5e-5, 2e-4][k % 3]
            force = F + rng.normal(0.0, 5e3)
            M = np.zeros((ss.order + 1, ss.order + 1))
            M[:-1, :-1], M[:-1, -1] = ss.A, ss.B
            E = expm(M * h)
            x = E[:-1, :-1] @ x + E[:-1, -1] * (force - F)
            w, _ = s.step(force, h)
            ref = ss.C @ x
            errs.append(abs(w - w0 - ref))
            dyn.append(abs(ref))
        s.close()
        err = max(errs) / max(dyn)
        # measured 2e-15 to 6.8e-15
        assert err <= 3e-14, f"{pad} at {F} N: |CS - ZOH| = {err:.2e} of the dynamic part"


def test_fmi3_equals_fmi2_at_a_non_grid_load_with_rates(unzipped):
    a = Slave(unzipped, "native", "medium", start={"static_load": 71e3})
    b = Slave(unzipped, "native3", "medium", start={"static_load": 71e3})
    rng = np.random.default_rng(2)
    for k in range(200):
        f, r = 71e3 + rng.normal(0, 3e3), list(rng.normal(0, 1e6, 3))
        assert a.step(f, 1e-4, r) == b.step(f, 1e-4, r)
    a.close(), b.close()


def test_model_description_publishes_the_range(fmus, unzipped, lfits):
    for kind in ("native", "native3"):
        md = unzipped[kind][0]
        v = {x.name: x for x in md.modelVariables}
        lo = max(f.load_range[0] for f in lfits.values())
        hi = min(f.load_range[1] for f in lfits.values())
        assert (float(v["static_load"].min), float(v["static_load"].max)) == (lo, hi) \
            == (20e3, 142.5e3)
        assert float(v["static_load"].start) == 100e3
        f = v["load_filter_frequency"]
        assert f.valueReference == 13 and f.causality == "parameter"
        assert (float(f.start), float(f.min), float(f.max)) == (0.0, 0.0, 20.0)
        assert md.numberOfContinuousStates == max(
            a.order + b.order for fl in lfits.values() for a, b in zip(fl.models, fl.models[1:]))
        assert fmus[kind].stat().st_size <= 2e6  # issue 11: the FMU stays small (0.28 MB)
        if kind == "native3":
            assert v["time"].valueReference == 14
            assert v["modal_state[1]"].valueReference == 15


@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("pad,start,needle", [
    ("medium", {"static_load": 19e3}, "static_load = 19000 N is outside the loads pad "
     "'medium' serves: allowed 20000 to 142500 N"),
    ("stiff", {"static_load": 150e3}, "static_load = 150000 N is outside the loads pad "
     "'stiff' serves: allowed 20000 to 143600 N"),
    ("medium", {"static_load": 143e3}, "static_load = 143000 N is outside the loads pad "
     "'medium' serves: allowed 20000 to 142500 N"),
    ("medium", {"load_filter_frequency": 25.0}, "load_filter_frequency = 25 Hz is outside "
     "its range: allowed 0 to 20 Hz"),
    ("medium", {"load_filter_frequency": -1.0}, "load_filter_frequency = -1 Hz is outside"),
])
def test_out_of_range_parameters_are_refused_at_exit_initialisation(
        unzipped, capfd, kind, pad, start, needle):
    with pytest.raises(Exception, match="status 3"):
        Slave(unzipped, kind, pad, logging=True, start=start)
    assert needle in "".join(capfd.readouterr()), needle


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_the_edges_of_a_pads_range_are_served(unzipped, kind):
    for pad, F in (("stiff", 143.6e3), ("medium", 142.5e3), ("soft", 20e3)):
        s = Slave(unzipped, kind, pad, start={"static_load": F})
        assert s.get("static_load") == [F]
        s.close()


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_fmpy_simulate_with_a_load_out_of_range_fails_with_the_range(fmus, kind):
    res = subprocess.run([sys.executable, "-m", "fmpy", "simulate", str(fmus[kind]),
                          "--stop-time", "0.001", "--start-values", "static_load", "1e3"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode != 0
    assert ("static_load = 1000 N is outside the loads pad 'medium' serves: allowed 20000 to "
            "142500 N") in res.stdout + res.stderr, res.stdout + res.stderr
    assert "ExitInitializationMode failed with status 3" in res.stderr


def test_model_exchange_refuses_the_load_filter(unzipped, capfd):
    md, folder = unzipped["native"]
    m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    m.instantiate(loggingOn=True)
    m.setupExperiment(startTime=0.0)
    m.setReal([13], [2.0])
    m.enterInitializationMode()
    with pytest.raises(Exception, match="status 3"):
        m.exitInitializationMode()
    assert "load_filter_frequency = 2 Hz: model exchange supports only 0" in "".join(
        capfd.readouterr())
    m.freeInstance()


# ---- issue 23 item 2: the load-scheduled model in model exchange ----------------------
# (FMUs built with build-fmu --model-exchange-load-filter)

@pytest.fixture(scope="module")
def me_unzipped(tmp_path_factory):
    from fmu_driver import unzip_all
    out = tmp_path_factory.mktemp("native_me_load")
    return unzip_all(build_fmus(out, kinds=("native", "native3"), me_load_filter=True),
                     tmp_path_factory)


def test_model_exchange_load_filter_states(unzipped, me_unzipped, lfits):
    """The model-exchange states of a build with the load filter: every grid fit's, the
    first ones (the largest blend of two neighbours) at the value references of the default
    build, then the filter's filtered_load and filtered_load_rate; the co-simulation
    variables unchanged."""
    n_blend = max(a.order + b.order for fl in lfits.values()
                  for a, b in zip(fl.models, fl.models[1:]))
    n_all = max(sum(m.order for m in fl.models) for fl in lfits.values())
    for kind in ("native", "native3"):
        md, md0 = me_unzipped[kind][0], unzipped[kind][0]
        v = {x.name: x.valueReference for x in md.modelVariables}
        v0 = {x.name: x.valueReference for x in md0.modelVariables}
        assert md.numberOfContinuousStates == n_all + 2 and md0.numberOfContinuousStates == n_blend
        assert all(v[k] == r for k, r in v0.items())  # added, never renumbered
        s0 = v["modal_state[1]"]
        assert v["filtered_load"] == s0 + 2 * n_blend + n_all - n_blend
        assert v["der(filtered_load_rate)"] == s0 + 2 * (n_all + 2) - 1

RAMP = ([0.0, 1.0, 9.0, 10.0], [100e3, 100e3, 30e3, 30e3])


def me_model(unzipped, kind, pad, load, f_c):
    """An instance of the FMI 2.0 / 3.0 model-exchange interface in continuous-time mode
    with ``load_filter_frequency = f_c``; returns ``(model, n, set_force, get_real, dx)``."""
    from fmpy.fmi3 import FMU3Model
    md, folder = unzipped[kind]
    n = md.numberOfContinuousStates
    if kind == "native":
        m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
        m.instantiate()
        m.setupExperiment(startTime=0.0)
        m.setString([3], [pad])
        m.setReal([4, 13], [load, f_c])
        m.enterInitializationMode()
        m.exitInitializationMode()
        m.enterEventMode()
        m.newDiscreteStates()
        set_real, get_real, dx = m.setReal, m.getReal, m.getDerivatives
    else:
        m = FMU3Model(guid=md.guid, unzipDirectory=folder,
                      modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
        m.instantiate()
        m.setString([3], [pad])
        m.setFloat64([4, 13], [load, f_c])
        m.enterInitializationMode(startTime=0.0)
        m.exitInitializationMode()
        m.updateDiscreteStates()
        set_real, get_real, dx = m.setFloat64, m.getFloat64, m.getContinuousStateDerivatives
    m.enterContinuousTimeMode()
    return m, n, lambda F: set_real([0], [F]), get_real, dx


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_model_exchange_ramp_under_cvode_follows_the_static_curve(me_unzipped, ramp_run, kind,
                                                                   capsys):
    """The issue's ramp, 100 -> 30 kN over 8 s, as the contact force of the model-exchange
    FMU with load_filter_frequency = 2 Hz, integrated by CVode (fmpy's SUNDIALS binding;
    the harness sets the force of the ramp at every right-hand-side evaluation, so the
    input is continuous, not held between output points): the rail displacement within 1 %
    of ``railtrack equilibrium --load F(t)`` at 20 instants, and close to the co-simulation
    of the same model (``ramp_run``, force held over 2e-4 s steps)."""
    from fmpy.sundials import CVodeSolver
    m, n, set_force, get_real, get_dx = me_model(me_unzipped, kind, "medium", 100e3, 2.0)

    def set_time(t):
        m.setTime(t)
        set_force(float(np.interp(t, *RAMP)))
    solver = CVodeSolver(nx=n, nz=0, get_x=m.getContinuousStates, set_x=m.setContinuousStates,
                         get_dx=get_dx, get_z=m.getEventIndicators,
                         get_nominals=m.getNominalsOfContinuousStates, set_time=set_time,
                         input=None, startTime=0.0, maxStep=0.05, relativeTolerance=1e-6,
                         maxNumSteps=100000)
    h, force, w_cs = ramp_run
    worst, gap, t = 0.0, 0.0, 0.0
    for tk in np.linspace(0.5, 10.0, 20):
        t = solver.step(t, tk)[2]
        set_time(t)
        w = get_real([1])[0]
        worst = max(worst, abs(w / cli_w0("medium", np.interp(t, *RAMP), capsys) - 1))
        gap = max(gap, abs(w / w_cs[int(round(t / h)) - 1] - 1))
    del solver
    m.terminate()
    m.freeInstance()
    print(f"{kind}: model exchange under CVode, ramp 100 -> 30 kN: worst {worst:.3%} off the "
          f"static curve, {gap:.1e} off the co-simulation")
    # measured 0.50 % (as co-simulation: near the zone transition at 33.9 kN)
    assert worst <= 0.01, f"w(t) vs w0(F(t)): {worst:.2%} (bound 1 %)"
    assert gap <= 3e-7  # measured 5e-8 (CVode's tolerance; the held force's midpoint values)


def frozen_response(unzipped, pad, load, f):
    """The load-scheduled model-exchange FMU linearised about rest at ``load`` (states and
    input perturbed, derivatives and output read back): checks its structure (the grid fits
    driven by F - Fm, the filter driven by F alone, idle states inert) and returns the
    frequency response w/F at ``f`` (Hz), the active modal poles and the filter's block."""
    m, n, set_force, get_real, get_dx = me_model(unzipped, "native", pad, load, 2.0)
    x0 = np.zeros(n)
    x0[-2] = load  # the filter at rest under the load

    def at(x, F):
        m.setContinuousStates((c_double * n)(*x), n)
        set_force(F)
        dx = (c_double * n)()
        get_dx(dx, n)
        return np.array(dx), get_real([1])[0]
    A, C = np.empty((n, n)), np.empty(n)
    for i in range(n):  # central differences: the output is nonlinear in Fm only
        e = np.zeros(n)
        e[i] = 1.0
        (dp, wp), (dm, wm) = at(x0 + e, load), at(x0 - e, load)
        A[:, i], C[i] = (dp - dm) / 2, (wp - wm) / 2
    (dp, wp), (dm, wm) = at(x0, load + 1.0), at(x0, load - 1.0)
    B, D = (dp - dm) / 2, (wp - wm) / 2
    m.terminate()
    m.freeInstance()
    nm = n - 2
    act = np.flatnonzero(np.abs(A[:nm, :nm]).sum(axis=0) + np.abs(B[:nm]) > 0)
    idle = np.setdiff1d(np.arange(nm), act)
    assert not A[idle].any() and not A[:, idle].any() and not C[idle].any() and D == 0.0
    assert np.array_equal(A[act, nm], -B[act]) and not A[act, nm + 1].any()
    assert not A[nm:, :nm].any()
    Amm, Bm, Cm, Aff, Bf, Cf = A[np.ix_(act, act)], B[act], C[act], A[nm:, nm:], B[nm:], C[nm:]
    s = 2j * np.pi * np.asarray(f)
    det = (s - Aff[0, 0]) * (s - Aff[1, 1]) - Aff[0, 1] * Aff[1, 0]
    Hm = ((s - Aff[1, 1]) * Bf[0] + Aff[0, 1] * Bf[1]) / det  # Fm / F
    Hv = ((s - Aff[0, 0]) * Bf[1] + Aff[1, 0] * Bf[0]) / det  # Fm' / F
    lam, V = np.linalg.eig(Amm)  # modal blocks: distinct poles, V well conditioned
    alpha = ((Cm @ V) * np.linalg.solve(V, Bm)) @ (1 / (s[None, :] - lam[:, None]))
    return alpha * (1 - Hm) + Cf[0] * Hm + Cf[1] * Hv, lam, (Aff, Bf)


@pytest.mark.parametrize("pad,load", [("medium", 100e3), ("medium", 50e3), ("soft", 35010.0),
                                      ("stiff", 77777.0), ("medium", 25e3)])
def test_model_exchange_scheduled_at_a_frozen_load(params, me_unzipped, pad, load):
    """At every frozen load the load-scheduled model-exchange state equation is stable, its
    filter the critically damped one at 2 Hz, its static compliance dw0/dF of the
    equilibrium (central differences of ``solve_equilibrium``), its receptance above the
    filter the analytical causal one at that load (the blend's fit), and its mobility
    ``i w G`` passive but for a sliver below 0.2 Hz (the Hermite slope of w0 against the
    blend's static gain, 3e-4 apart: measured -2.4e-5 of |Y| at worst)."""
    f = np.geomspace(1e-3, 2e4, 3000)
    G, lam, (Aff, Bf) = frozen_response(me_unzipped, pad, load, f)
    wc = 2 * np.pi * 2.0
    assert lam.real.max() < 0
    assert np.allclose(Aff, [[0.0, 1.0], [-wc * wc, -2 * wc]], rtol=1e-14, atol=0)
    assert np.allclose(Bf, [0.0, wc * wc], rtol=1e-14, atol=0)
    v = params.variant(pad)
    dF = 1e-3 * load
    slope = (solve_equilibrium(v.law, params.EI, load + dF, w_limit=v.w_limit).w0
             - solve_equilibrium(v.law, params.EI, load - dF, w_limit=v.w_limit).w0) / (2 * dF)
    G0 = frozen_response(me_unzipped, pad, load, [1e-9])[0][0]
    static = abs(G0 / slope - 1)
    band = (f >= 30.0) & (f <= 700.0)  # |H| <= 0.5 %; at 6 Hz (|H| = 10 %) 0.9 % off
    ref, _ = causal(params, pad, load, f[band])
    err = np.max(np.abs(G[band] - ref)) / np.max(np.abs(ref))
    Y = 2j * np.pi * f * G
    margin = Y.real / np.abs(Y)
    print(f"{pad} {load:g} N frozen: receptance 30-700 Hz {err:.2%} off the causal one; "
          f"passivity margin {margin.min():.1e} (at {f[np.argmin(margin)]:.3g} Hz), "
          f"{margin[f >= 0.2].min():.1e} from 0.2 Hz; static compliance {static:.1e} off")
    # the Hermite curve's slope: 0.9 % off 1.5 kN above the soft pad's transition (w0'' is
    # singular there; w0 itself within 5e-6)
    assert static <= 0.02
    assert err <= 0.006  # the blend's fit error (<= 0.4 %) and the filter's leak
    assert margin[f >= 0.2].min() >= 0.0
    assert margin.min() >= -1e-4  # measured -2.4e-5 (50 kN, at 0.09 Hz)


# ---- item 4: load-scheduled co-simulation --------------------------------------------

def ramp(h, T=10.0, t0=1.0, t1=9.0, F0=100e3, F1=30e3):
    """Force held over step k (its midpoint value): F0 until t0, linear to F1 at t1, then F1."""
    t = (np.arange(int(round(T / h))) + 0.5) * h
    return np.interp(t, [0.0, t0, t1, T], [F0, F0, F1, F1])


@pytest.fixture(scope="module")
def ramp_run(unzipped):
    h = 2e-4
    force = ramp(h)
    s = Slave(unzipped, "native", "medium", start={"load_filter_frequency": 2.0})
    w = np.array([s.step(f, h)[0] for f in force])
    s.close()
    return h, force, w


def test_slow_ramp_follows_the_static_curve_of_the_cli(ramp_run, capsys):
    h, force, w = ramp_run
    t_end = h * np.arange(1, force.size + 1)
    worst = 0.0
    for tk in np.linspace(0.5, 10.0, 20):
        k = int(round(tk / h)) - 1
        F_now = np.interp(t_end[k], [0.0, 1.0, 9.0, 10.0], [100e3, 100e3, 30e3, 30e3])
        worst = max(worst, abs(w[k] / cli_w0("medium", F_now, capsys) - 1))
    # measured 0.50 %, near the zone transition (33.9 kN) where w0'' is singular
    assert worst <= 0.01, f"w(t) vs w0(F(t)): {worst:.2%} (bound 1 %)"


def test_scheduled_run_equals_the_python_reference(params, ramp_run, lfits):
    h, force, w = ramp_run
    _, w_ref, _ = simulate_scheduled(lfits["medium"], force, h, load=100e3, f_filter=2.0)
    err = np.max(np.abs(w - w_ref)) / np.max(np.abs(w_ref))
    dyn = np.max(np.abs(w - w_ref)) / np.max(np.abs(w_ref - w_ref[0]))
    # measured 3.3e-13 of w, 6.0e-13 of its change
    assert err <= 1.5e-12, f"|FMU - simulate_scheduled| = {err:.2e} of w ({dyn:.2e} of its change)"


@pytest.mark.parametrize("f_hz", [50.0, 300.0])
def test_fast_components_about_a_load_see_its_receptance(params, unzipped, f_hz):
    F, amp, h = 50e3, 2e3, 1e-5
    periods = int(round(0.15 * f_hz))
    T = periods / f_hz
    n = int(round(T / h))
    t_mid = (np.arange(n) + 0.5) * h
    force = F + amp * np.sin(2 * np.pi * f_hz * t_mid)
    s = Slave(unzipped, "native", "stiff", start={"load_filter_frequency": 2.0,
                                                  "static_load": F})
    w = np.array([s.step(x, h)[0] for x in force])
    s.close()
    t_end = h * np.arange(1, n + 1)
    keep = t_end > T / 3  # the last two thirds: transients of the stiff track gone
    keep &= t_end <= T / 3 + int(periods * 2 / 3) / f_hz
    basis = np.exp(1j * 2 * np.pi * f_hz * t_end[keep])
    ws = w[keep]
    X = np.column_stack([basis, basis.conj(), np.ones(ws.size)])
    coef = np.linalg.lstsq(X, ws.astype(complex), rcond=None)[0]
    # F = F + amp sin = F + amp (e^{iωt} - e^{-iωt}) / (2i): the e^{iωt} amplitude of w is
    # alpha amp / (2i)
    measured = coef[0] * 2j / amp
    alpha, _ = causal(params, "stiff", F, np.array([f_hz]))
    err = abs(measured / alpha[0] - 1)
    # measured 0.097 % (50 Hz), 0.033 % (300 Hz): the blend's fit error at 50 kN
    assert err <= 0.005, f"at {f_hz} Hz: |w / F| off the receptance at {F} N by {err:.3%}"


def test_scheduled_beyond_the_range_clamps_and_warns_once(unzipped, lfits, capfd):
    h = 1e-3
    force = np.concatenate([np.linspace(30e3, 10e3, 2000), np.full(1000, 10e3),
                            np.linspace(10e3, 15e3, 1000)])
    s = Slave(unzipped, "native3", "medium", logging=True,
              start={"load_filter_frequency": 5.0, "static_load": 30e3})
    w = np.array([s.step(f, h)[0] for f in force])
    s.close()
    out = "".join(capfd.readouterr())
    assert out.count("left the range pad 'medium' serves (20000 to 142500 N)") == 1, out
    _, w_ref, fbar = simulate_scheduled(lfits["medium"], force, h, load=30e3, f_filter=5.0)
    assert fbar.min() < 12e3
    err = np.max(np.abs(w - w_ref)) / np.max(np.abs(w_ref))
    assert err <= 5e-15, f"clamped: |FMU - simulate_scheduled| = {err:.2e} (measured 8.8e-16)"


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_scheduled_state_get_set_and_serialise(unzipped, kind):
    """The filter state and every grid model's state come back (the ramp crosses grid
    loads after the state was taken)."""
    s = Slave(unzipped, kind, "soft", start={"load_filter_frequency": 3.0, "static_load": 80e3})
    get, ser, deser, put = s.state_api()
    for k in range(500):
        s.step(80e3 - 40.0 * k, 1e-3)
    state = get()
    blob = ser(state)
    t_saved = s.t
    first = [s.step(60e3 - 100.0 * k, 1e-3) for k in range(300)]
    put(state)
    s.t = t_saved
    again = [s.step(60e3 - 100.0 * k, 1e-3) for k in range(300)]
    put(deser(blob))
    s.t = t_saved
    third = [s.step(60e3 - 100.0 * k, 1e-3) for k in range(300)]
    assert first == again == third
    assert first[0] != first[-1]
    s.close()


def scheduled_cubic_reference(fits, f_filter, load, U, h):
    """Second method for the load-scheduled step under force cubics: per grid model the
    matrix exponential of (filter, model, polynomial input) over each step, written here
    (the C FMU steps each modal block in closed form with the quadratic particular solution
    of the filter's deviation). ``U`` (n, 4): Taylor coefficients of the total force per
    step. Returns w (m) and the filtered load (N) at the step ends."""
    wc = 2 * np.pi * f_filter
    Af = np.array([[0.0, 1.0], [-wc ** 2, -2 * wc]])
    maps = []
    for m in fits.models:
        k = m.order
        M = np.zeros((6 + k, 6 + k))
        M[:2, :2] = Af
        M[1, 2 + k] = wc ** 2  # the filter is driven by F
        M[2:2 + k, 0] = -m.B
        M[2:2 + k, 1] = 0.0
        M[2:2 + k, 2:2 + k] = m.A
        M[2:2 + k, 2 + k] = m.B  # and every grid model by F - Fm
        M[2 + k:5 + k, 3 + k:6 + k] = np.eye(3)
        maps.append(expm(M * h))
    xf = np.array([load, 0.0])
    xs = [np.zeros(m.order) for m in fits.models]
    w, fbar = [], []
    for u in U:
        for i, (m, E) in enumerate(zip(fits.models, maps)):
            k = m.order
            z = E @ np.concatenate([xf, xs[i], u])
            xs[i] = z[2:2 + k]
            xf_new = z[:2]
        xf = xf_new
        j, lam = fits.weights(min(max(xf[0], fits.loads[0]), fits.loads[-1]))
        dyn = (1 - lam) * fits.models[j].C @ xs[j] + lam * fits.models[j + 1].C @ xs[j + 1]
        w.append(float(fits.static_deflection(xf[0]) + dyn))
        fbar.append(xf[0])
    return np.array(w), np.array(fbar)


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_scheduled_with_rate_inputs_is_the_exact_step_of_the_cubic(unzipped, lfits, kind):
    """load_filter_frequency > 0 with contact_force_rate, _rate2, _rate3 (the hermite
    coupling's inputs): a ramp of -100 kN/s plus random dynamic cubics per step against the
    augmented matrix exponential of the whole scheduled system; the filtered load crosses
    grid loads (the blend changes interval within the run)."""
    rng = np.random.default_rng(5)
    h, n, f_c, start = 2e-4, 600, 2.0, 60.5e3
    t0 = h * np.arange(n)
    U = np.zeros((n, 4))
    U[:, 0] = start - 1e5 * t0 + rng.normal(0, 3e3, n)  # down 12 kN over the run
    U[:, 1] = -1e5 + rng.normal(0, 3e3 / h, n)
    U[:, 2] = rng.normal(0, 3e3 / h ** 2, n)
    U[:, 3] = rng.normal(0, 3e3 / h ** 3, n)
    s = Slave(unzipped, kind, "medium", start={"load_filter_frequency": f_c,
                                                "static_load": start})
    w = np.array([s.step(u[0], h, rates=u[1:])[0] for u in U])
    s.close()
    ref, fbar = scheduled_cubic_reference(lfits["medium"], f_c, start, U, h)
    grid = np.asarray(lfits["medium"].loads)
    crossed = np.count_nonzero((grid < fbar.max()) & (grid > fbar.min()))
    assert crossed >= 1, (fbar.min(), fbar.max())
    err = np.max(np.abs(w - ref)) / np.max(np.abs(ref - ref[0]))
    print(f"{kind}: scheduled with rates vs expm reference {err:.2e} of the change of w, "
          f"filtered load {fbar.min():.0f}-{fbar.max():.0f} N across {crossed} grid loads")
    # measured 8.7e-15 (the Taylor series of F - Fm; the closed form with the quadratic
    # particular solution, cancelling by its 1/wc^3 terms, gave 2.3e-7 on a slower ramp)
    assert err <= 5e-14


@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("h", [0.5, 5.0, 30.0, 1000.0])
def test_long_scheduled_steps_are_the_exact_step(unzipped, lfits, kind, h):
    """Long steps of the load-following model (20 Hz filter) under a held 80 kN: where the
    filter's deviation dies out within the step (w_c h up to 1.3e5) while slow blocks have
    not, the blocks' gains e^{-w_c h} phi_j(nu h) h^j over- and underflow as a product (NaN
    at h = 1000 s before); against the matrix exponential of the whole scheduled system."""
    f_c, start = 20.0, 100e3
    U = np.array([[80e3, 0.0, 0.0, 0.0]] * 3)
    s = Slave(unzipped, kind, "medium", start={"load_filter_frequency": f_c,
                                                "static_load": start})
    w = np.array([s.step(u[0], h)[0] for u in U])
    s.close()
    ref, _ = scheduled_cubic_reference(lfits["medium"], f_c, start, U, h)
    err = np.max(np.abs(w - ref)) / abs(ref[0] - lfits["medium"].static_deflection(start))
    print(f"{kind} h = {h:g} s: {err:.1e} of the change of w")
    assert np.all(np.isfinite(w)) and err <= 1e-10


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("spec", ["medium@55000@0", "soft@55000@2"])
def test_valgrind_clean_at_a_non_grid_load_and_scheduled(unzipped, host, kind, spec):
    res = run_host(host, unzipped, kind, spec, "life",
                   tool=["valgrind", "--error-exitcode=3", "--leak-check=full",
                         "--errors-for-leak-kinds=definite,indirect,possible"])
    assert res.returncode == 0 and "life ok" in res.stdout, res.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in res.stderr


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_sources_compile_clean_under_strict_warnings(fmus, tmp_path, kind):
    """The C files the FMU lists (FMI 2.0 ``SourceFiles``, FMI 3.0 ``buildDescription.xml``:
    what a host that builds from sources compiles) are every C file of its ``sources/`` and
    compile clean from that folder alone, -pedantic -Wshadow -Wconversion on top of the
    build's flags (gcc; the build itself keeps CFLAGS, since MinGW's isfinite trips
    -Wconversion)."""
    import re
    from railtrack.fmu.native import CFLAGS
    with zipfile.ZipFile(fmus[kind]) as z:
        z.extractall(tmp_path)
        listing = z.read("modelDescription.xml" if kind == "native"
                         else "sources/buildDescription.xml").decode()
    src = tmp_path / "sources"
    listed = list(dict.fromkeys(re.findall(r'<(?:Source)?File name="([^"]+)"', listing)))
    assert sorted(listed) == sorted(p.name for p in src.glob("*.c")), listed
    res = subprocess.run(["cc", *CFLAGS, "-pedantic", "-Wshadow", "-Wconversion", "-shared",
                          "-fPIC", f"-I{src}", *(str(src / f) for f in listed),
                          "-o", str(tmp_path / "x.so"), "-lm"], capture_output=True, text=True)
    assert res.returncode == 0 and not res.stderr, res.stderr


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
def test_valgrind_clean_in_model_exchange_with_the_load_filter(me_unzipped, host, tmp_path):
    """The load-scheduled model in model exchange from a C host (tests/c_host/me_host.c:
    states, derivatives, outputs and state variables through 200 Euler steps under a falling
    force), under valgrind: no error, no leak; and the co-simulation life cycle of that
    build (the C host's ``life``) too."""
    from fmu_driver import binary, fmi_header_dir
    from pathlib import Path
    exe = tmp_path / "me_host"
    subprocess.run(["cc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                    f"-I{fmi_header_dir()}", str(Path(__file__).parent / "c_host" / "me_host.c"),
                    "-o", str(exe), "-ldl"], check=True)
    lib, md = binary(me_unzipped, "native")
    res = subprocess.run(["valgrind", "--error-exitcode=3", "--leak-check=full",
                          "--errors-for-leak-kinds=definite,indirect,possible", str(exe),
                          str(lib), md.guid, str(md.numberOfContinuousStates), "200", "1e-7"],
                         env={}, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0 and "me ok" in res.stdout, res.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in res.stderr
    for kind in ("native", "native3"):
        res = run_host(host, me_unzipped, kind, "soft@55000@2", "life",
                       tool=["valgrind", "--error-exitcode=3", "--leak-check=full",
                             "--errors-for-leak-kinds=definite,indirect,possible"])
        assert res.returncode == 0 and "life ok" in res.stdout, res.stderr[-3000:]
        assert "ERROR SUMMARY: 0 errors" in res.stderr


def test_build_fmu_cli_with_the_load_filter_in_model_exchange(tmp_path, capsys):
    """``build-fmu --model-exchange-load-filter``: native FMUs whose model exchange takes
    load_filter_frequency (the states of every grid fit and the filter's); refused with
    several wheels and with the bay FMUs."""
    from fmpy import read_model_description
    out = tmp_path / "me"
    assert cli_main(["build-fmu", "--model-exchange-load-filter", "--out", str(out),
                     "--json"]) == 0
    built = json.loads(capsys.readouterr().out)
    md = read_model_description(built["native"])
    names = {v.name for v in md.modelVariables}
    assert {"filtered_load", "filtered_load_rate"} <= names
    assert md.description.split("load_filter_frequency > 0")[1].startswith(
        ": load-scheduled co-simulation (the static curve under slow load changes) and model "
        "exchange.")
    for extra, needle in ((["--wheels", "2", "--spacing", "2.5"], "is for one wheel"),
                          (["--support", "discrete"], "continuous foundation")):
        capsys.readouterr()
        assert cli_main(["build-fmu", "--model-exchange-load-filter", "--out",
                         str(tmp_path / "x")] + extra) == 2
        assert needle in capsys.readouterr().err


def test_model_exchange_output_is_continuous_in_the_filtered_load(me_unzipped, lfits):
    """The load-scheduled output ``w0(Fm) + sum_i lam_i(Fm) C_i x_i`` is continuous in the
    filtered load: with every modal state set at random (unit size), Fm moved across a grid
    load (where the blend passes from one interval's pair to the next) by 2 eps changes w
    by O(eps), as it does away from a grid load."""
    m, n, set_force, get_real, _ = me_model(me_unzipped, "native", "medium", 60e3, 2.0)
    x = np.random.default_rng(5).normal(0.0, 1.0, n)

    def w_at(Fm):
        x[-2] = Fm
        m.setContinuousStates((c_double * n)(*x), n)
        set_force(Fm)
        return get_real([1])[0]
    grid = np.asarray(lfits["medium"].loads)
    steps = []
    for Fg in grid[[3, len(grid) // 2, -4]]:
        mid = 0.5 * (Fg + grid[np.searchsorted(grid, Fg) + 1])  # not a grid load
        steps.append([(abs(w_at(Fg + eps) - w_at(Fg - eps)),
                       abs(w_at(mid + eps) - w_at(mid - eps))) for eps in (1e-2, 1e-5)])
    m.terminate()
    m.freeInstance()
    for (across, inside), (across_small, inside_small) in steps:
        # a jump would stay; measured: across a grid load the change falls like eps (like
        # sqrt(eps) where the interval's blend origin is that load, a transition load:
        # lam is linear in sqrt(F - o_j)), inside an interval like eps
        assert across_small <= 1.5 * np.sqrt(1e-3) * across
        assert inside_small <= 1.5e-3 * inside
