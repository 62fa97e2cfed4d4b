"""The native (C) track FMUs, built fresh: agreement with the PythonFMU slave in a C host
without Python, exact response to polynomial forces, model exchange, FMI 3.0 through fmpy,
an edited model description, rebuild from sources, life cycle, memory (valgrind) and the
Windows cross-build. What every kind of track FMU promises alike (conformance, the rules,
state, reset, independent instances) is checked on each kind in ``tests/test_fmu.py``;
both drive the FMUs through ``tests/fmu_driver.py``."""
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, simulate_fmu
from fmpy.fmi2 import FMU2Model
from scipy.linalg import expm

from fmu_driver import (PADS, Slave, edited_fmu, fmpy_simulate, host, run_host,  # noqa: F401
                        steps_and_forces, unzipped, write_steps)
from railtrack.cli import main as cli_main
from railtrack.statespace.fits import load_fit, model_of
from railtrack.fmu.native import fmi_header_dir


@pytest.fixture(scope="module")
def fmus(tmp_path_factory, capsys_module=None):
    out = tmp_path_factory.mktemp("fmus")
    assert cli_main(["build-fmu", "--out", str(out)]) == 0
    paths = {"python": out / "RailTrack.fmu", "native": out / "RailTrackNative.fmu",
             "native3": out / "RailTrackNative3.fmu"}
    assert all(p.is_file() for p in paths.values())
    return paths


# ---- agreement with the PythonFMU slave, in a host without Python ----------------------

@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("pad", PADS)
def test_c_host_reproduces_the_pythonfmu_slave(params, unzipped, host, tmp_path, kind, pad):
    n = 20_000
    h, force = steps_and_forces(n, seed=PADS.index(pad))
    steps = write_steps(tmp_path / "steps.txt", h, force)
    res = run_host(host, unzipped, kind, pad, "run", steps, tmp_path / "out.txt")
    assert res.returncode == 0, res.stderr
    got = np.loadtxt(tmp_path / "out.txt")
    py = Slave(unzipped, "python", pad)
    ref = np.array([py.step(F, hi)[0] for F, hi in zip(force, h)])
    py.close()
    w0 = load_fit(params, pad)["static_deflection"]
    dyn = np.max(np.abs(ref - w0))
    err = np.max(np.abs(got - ref))
    assert got.shape == (n,)
    # measured 1.6e-15 of the dynamic part (the issue asks for 1e-9)
    assert err <= 8e-15 * dyn, f"max |C host - PythonFMU| = {err:.3e} m = {err / dyn:.2e} of {dyn:.3e} m"


# ---- exactness for polynomial forces ------------------------------------------------

def augmented_reference(ss, coeffs, t_end_list):
    """States and outputs under dF(t) = sum_k c_k t^k / k! (k <= 3), by the matrix
    exponential of the system augmented with the input chain p0' = p1, ..., p3' = 0."""
    n = ss.order
    M = np.zeros((n + 4, n + 4))
    M[:n, :n] = ss.A
    M[:n, n] = ss.B
    for k in range(3):
        M[n + k, n + k + 1] = 1.0
    z0 = np.concatenate([np.zeros(n), coeffs])
    out = []
    for t in t_end_list:
        z = expm(M * t) @ z0
        x, u = z[:n], z[n]
        out.append((ss.C @ x, ss.C @ (ss.A @ x + ss.B * u)))
    return np.array(out)


def poly(coeffs, t):
    """Value and derivatives 1..3 of sum_k c_k t^k / k!."""
    c0, c1, c2, c3 = coeffs
    return (c0 + c1 * t + c2 * t ** 2 / 2 + c3 * t ** 3 / 6, c1 + c2 * t + c3 * t ** 2 / 2,
            c2 + c3 * t, c3)


@pytest.mark.parametrize("order", [1, 2, 3])
@pytest.mark.parametrize("kind,via", [("native", "derivatives"), ("native", "inputs"),
                                      ("native3", "inputs")])
def test_response_to_a_polynomial_force_is_exact(params, unzipped, order, kind, via):
    pad = "soft"
    doc = load_fit(params, pad)
    ss = model_of(doc)
    coeffs = np.array([2e3, 4e5, 3e8, 2e11])[:order + 1]
    coeffs = np.concatenate([coeffs, np.zeros(4 - coeffs.size)])
    h = np.array([1e-4, 3e-5, 2e-4, 7e-6, 1e-3, 5e-5] * 3)
    t_end = np.cumsum(h)
    ref = augmented_reference(ss, coeffs, t_end)
    s = Slave(unzipped, kind, pad)
    got, zoh = [], []
    for t0, hi in zip(t_end - h, h):
        value, *rates = poly(coeffs, t0)
        got.append(s.step(doc["static_load"] + value, hi, rates, via == "derivatives"))
    s.close()
    got = np.array(got)
    got[:, 0] -= doc["static_deflection"]
    scale = np.max(np.abs(ref), axis=0)
    err = np.max(np.abs(got - ref), axis=0) / scale
    assert np.all(err <= 2e-14), f"relative error (displacement, velocity): {err}"
    # the rates matter: a zero-order hold of the same samples is far off
    s = Slave(unzipped, kind, pad)
    zoh = np.array([s.step(doc["static_load"] + poly(coeffs, t0)[0], hi)
                    for t0, hi in zip(t_end - h, h)])
    s.close()
    assert np.max(np.abs(zoh[:, 0] - doc["static_deflection"] - ref[:, 0])) > 1e-3 * scale[0]


def test_rates_left_at_zero_are_a_zero_order_hold_like_the_python_slave(params, unzipped):
    h, force = steps_and_forces(300, seed=7)
    a, b = Slave(unzipped, "native", "stiff"), Slave(unzipped, "python", "stiff")
    ga = np.array([a.step(F, hi) for F, hi in zip(force, h)])
    gb = np.array([b.step(F, hi) for F, hi in zip(force, h)])
    a.close(), b.close()
    w0 = load_fit(params, "stiff")["static_deflection"]
    scale = np.max(np.abs(gb - [w0, 0.0]), axis=0)
    err = np.max(np.abs(ga - gb), axis=0) / scale
    assert np.all(err <= 1.5e-14), f"relative difference (displacement, velocity): {err}"


# ---- model exchange ------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["native", "native3"])
@pytest.mark.parametrize("pad,load", [("medium", None), ("soft", 44444.0)])  # 44.4 kN: a blend
def test_model_exchange_with_cvode_matches_co_simulation(params, fmus, kind, pad, load):
    T, h = 0.05, 1e-4
    start = {"pad": pad} if load is None else {"pad": pad, "static_load": load}
    load = params.load if load is None else load
    inp = np.array([(0.0, load + 1e4), (T, load + 1e4)],
                   dtype=[("time", np.float64), ("contact_force", np.float64)])
    kw = dict(start_values=start, input=inp, output=["rail_displacement", "static_deflection"],
              stop_time=T, output_interval=h)
    me = simulate_fmu(str(fmus[kind]), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=1e-9, **kw)
    cs = simulate_fmu(str(fmus[kind]), fmi_type="CoSimulation", step_size=h, **kw)
    w0 = cs["static_deflection"][0]
    if load == params.load:
        assert w0 == load_fit(params, pad)["static_deflection"]
    t = np.linspace(0.0, T, int(round(T / h)) + 1)
    w_me = np.interp(t, me["time"], me["rail_displacement"])
    w_cs = np.interp(t, cs["time"], cs["rail_displacement"])
    dyn = np.max(np.abs(w_cs - w0))
    err = np.max(np.abs(w_me - w_cs))
    assert dyn > 1e-5
    assert err <= 3e-8 * dyn, f"max |ME - CS| = {err:.3e} m = {err / dyn:.2e} of the dynamic part"


def test_model_exchange_derivatives_are_the_fit(params, unzipped):
    md, folder = unzipped["native"]
    doc = load_fit(params, "stiff")
    ss = model_of(doc)
    m = FMU2Model(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
    m.instantiate()
    m.setupExperiment(startTime=0.0)
    m.setString([3], ["stiff"])
    m.enterInitializationMode()
    m.setReal([0], [doc["static_load"] + 1234.5])
    m.exitInitializationMode()
    m.enterContinuousTimeMode()
    x = np.random.default_rng(3).normal(0, 1.0, md.numberOfContinuousStates)
    from ctypes import c_double
    xs = (c_double * x.size)(*x)
    m.setContinuousStates(xs, x.size)
    dx = (c_double * x.size)()
    m.getDerivatives(dx, x.size)
    ref = ss.A @ x[:ss.order] + ss.B * 1234.5
    err = np.max(np.abs(np.array(dx[:ss.order]) - ref)) / np.max(np.abs(ref))
    assert err <= 1e-14, f"relative error of the derivatives: {err:.2e}"
    w, v = m.getReal([1, 2])
    assert w == pytest.approx(doc["static_deflection"] + ss.C @ x[:ss.order], rel=1e-14, abs=0)
    assert v == pytest.approx(ss.C @ ref, rel=1e-12, abs=0)
    m.terminate()
    m.freeInstance()


# ---- FMI 3.0 through fmpy, edited and oddly placed FMUs -----------------------------------------------

def test_fmi3_co_simulation_through_fmpy_equals_fmi2(params, fmus):
    h, T = 1e-4, 0.03
    inp = np.array([(0.0, params.load), (0.01, params.load), (0.01, params.load + 1e4),
                    (T, params.load + 1e4)],
                   dtype=[("time", np.float64), ("contact_force", np.float64)])
    kw = dict(start_values={"pad": "stiff"}, input=inp, output=["rail_displacement",
                                                                 "rail_velocity"],
              step_size=h, stop_time=T, output_interval=h)
    r3 = simulate_fmu(str(fmus["native3"]), **kw)
    r2 = simulate_fmu(str(fmus["native"]), **kw)
    rp = simulate_fmu(str(fmus["python"]), **kw)
    assert np.array_equal(r3["rail_displacement"], r2["rail_displacement"])
    doc = load_fit(params, "stiff")
    dyn = np.max(np.abs(rp["rail_displacement"] - doc["static_deflection"]))
    assert dyn > 0
    err = np.max(np.abs(r3["rail_displacement"] - rp["rail_displacement"]))
    assert err <= 1e-9 * dyn, f"|FMI 3.0 - PythonFMU| = {err / dyn:.2e} of the dynamic part"


def test_edited_model_description_is_refused_at_instantiation(fmus, tmp_path):
    edited = edited_fmu(fmus["native"], tmp_path / "edited.fmu", lambda name, data: re.sub(
        rb'guid="\{[0-9a-f]', b'guid="{0', data, count=1) if name == "modelDescription.xml"
        else data)
    res = fmpy_simulate(edited)
    assert res.returncode != 0
    assert "does not match this binary" in res.stdout + res.stderr


def test_extraction_path_with_non_ascii_and_percent(params, fmus, tmp_path):
    folder = tmp_path / "spür %20 100%"
    extract(str(fmus["native"]), str(folder))
    res = simulate_fmu(str(folder), start_values={"pad": "soft"}, stop_time=0.001,
                       step_size=1e-4)
    assert res["rail_displacement"][-1] == load_fit(params, "soft")["static_deflection"]


# ---- portability, life cycle, memory -------------------------------------------------

@pytest.mark.skipif(not shutil.which("cmake"), reason="cmake not installed (.ci/run installs it)")
@pytest.mark.parametrize("kind", ["native", "native3"])
def test_rebuild_from_sources_with_fmpy(params, fmus, tmp_path, kind):
    from fmpy.build import build_platform_binary
    folder = tmp_path / "unzipped"
    extract(str(fmus[kind]), str(folder))
    shutil.rmtree(folder / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(folder), str(tmp_path / "build"),
                          cmake_options={"CMAKE_C_STANDARD_LIBRARIES:STRING": "-lm"})
    kw = dict(start_values={"pad": "medium", "contact_force": 1.1e5}, stop_time=0.01,
              step_size=1e-4)
    rebuilt = simulate_fmu(str(folder), **kw)
    original = simulate_fmu(str(fmus[kind]), **kw)
    assert np.array_equal(rebuilt["rail_displacement"], original["rail_displacement"])
    assert rebuilt["rail_displacement"][-1] > load_fit(params, "medium")["static_deflection"]


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_300_instantiate_step_free_cycles_in_the_c_host(unzipped, host, kind):
    res = run_host(host, unzipped, kind, "medium", "cycles", 300)
    assert res.returncode == 0 and res.stdout.strip() == "300 cycles", res.stderr


@pytest.mark.parametrize("kind", ["native", "native3"])
def test_life_cycle_in_the_c_host_refusals_state_reset(unzipped, host, kind):
    res = run_host(host, unzipped, kind, "medium", "life")
    assert res.returncode == 0 and "life ok" in res.stdout, res.stderr
    assert "pad is a fixed parameter" in res.stderr
    assert "unknown Real value reference 999" in res.stderr


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
@pytest.mark.parametrize("kind,mode", [("native", "life"), ("native", "cycles"),
                                       ("native3", "life"), ("native3", "cycles")])
def test_valgrind_finds_no_error_and_no_leak(unzipped, host, kind, mode):
    args = ["life"] if mode == "life" else ["cycles", 20]
    res = run_host(host, unzipped, kind, "medium", *args,
                   tool=["valgrind", "--error-exitcode=3", "--leak-check=full",
                         "--errors-for-leak-kinds=definite,indirect,possible"])
    assert res.returncode == 0, res.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in res.stderr


FMI2_FUNCTIONS = re.findall(r"FMI2_Export fmi2\w+TYPE\s+(fmi2\w+);",
                            (fmi_header_dir() / "fmi2Functions.h").read_text())
FMI3_FUNCTIONS = re.findall(r"FMI3_Export fmi3\w+TYPE\s+(fmi3\w+);",
                            (fmi_header_dir() / "fmi3Functions.h").read_text())


@pytest.mark.skipif(not shutil.which("x86_64-w64-mingw32-gcc"),
                    reason="x86_64-w64-mingw32-gcc not installed (.ci/run installs it)")
@pytest.mark.parametrize("kind,member,functions,count", [
    ("native", "binaries/win64/RailTrackNative.dll", FMI2_FUNCTIONS, 44),
    ("native3", "binaries/x86_64-windows/RailTrackNative3.dll", FMI3_FUNCTIONS, 75)])
def test_win64_binary_exports_every_fmi_function(fmus, tmp_path, kind, member, functions,
                                                  count):
    dll = tmp_path / "fmu.dll"
    with zipfile.ZipFile(fmus[kind]) as z:
        dll.write_bytes(z.read(member))
    dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True,
                          text=True, check=True).stdout
    exported = set(re.findall(r"\]\s+(fmi[23]\w+)", dump))
    assert len(functions) == count
    assert set(functions) <= exported, sorted(set(functions) - exported)
    assert "DLL Name: libgcc" not in dump   # statically linked runtime helpers


def test_no_generated_file_is_committed():
    src = Path(__file__).parent.parent / "fmu_src"
    assert not (src / "railtrack_fits.h").exists()
    from railtrack.fmu.native import MODEL_SOURCES
    for name in MODEL_SOURCES:
        text = (src / name).read_text()
        assert not re.search(r"\d\.\d{12,}", text), \
            f"{name}: fit numbers must come from the generator"


def test_libcosim_runs_the_native_fmu(params, fmus):
    """libcosim (through libcosimpy, a C++ host; measured 8e-16): a force
    step held for 100 steps of 1e-4 s, against the fit stepped in-process by scipy."""
    pytest.importorskip("libcosimpy", reason="libcosimpy is in the [test] extra")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from railtrack.statespace.siso import zoh

    h, n, force = 1e-4, 100, params.load + 1e4
    ex = CosimExecution.from_step_size(step_size=int(round(h * 1e9)))
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=str(fmus["native"]),
                                                         instance_name="track"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    assert ex.real_initial_value(slave_index=idx, variable_reference=0, value=force)
    assert ex.step(step_count=n)
    w, v = obs.last_real_values(slave_index=idx, variable_references=[1, 2])
    doc = load_fit(params, "medium")
    ss = model_of(doc)
    Phi, Gam = zoh(ss, h)
    x = np.zeros(ss.order)
    for _ in range(n):
        x = Phi @ x + Gam * 1e4
    ref = ss.C @ x
    err = abs(w - doc["static_deflection"] - ref) / abs(ref)
    assert err <= 4e-15, f"libcosim vs in-process: {err:.2e} of the dynamic part"


def test_fit_header_carries_the_fit_numbers_exactly(params, fmus):
    """The generated header holds every A, B, C entry of every grid load of models/load_fits
    bit for bit; the one at the parameter set's load is models/fits (today's fit)."""
    from railtrack.statespace.loadfits import read_load_fits
    with zipfile.ZipFile(fmus["native"]) as z:
        header = z.read("sources/railtrack_fits.h").decode()
    fits = re.split(r"/\* pad (\w+), static load ([0-9.e+]+) N", header)[1:]
    pads, loads, bodies = fits[0::3], [float(x) for x in fits[1::3]], fits[2::3]
    assert list(dict.fromkeys(pads)) == list(PADS)
    grids = {pad: read_load_fits(params, pad)["grid"] for pad in PADS}
    assert [(p, F) for p, F in zip(pads, loads)] == [(p, g["load"]) for p in PADS
                                                     for g in grids[p]]
    num = r"(-?[0-9.e+-]+)"
    seen_nominal = set()
    for pad, load, body in zip(pads, loads, bodies):
        doc = next(g for g in grids[pad] if g["load"] == load)
        if load == params.load:
            today = load_fit(params, pad)
            assert all(today[k] == doc[k] for k in ("A", "B", "C", "static_deflection"))
            seen_nominal.add(pad)
        A, B, C = (np.array(doc[k], dtype=float) for k in ("A", "B", "C"))
        B, C = B.reshape(-1), C.reshape(-1)
        port = r"\{" + num + r"\}"  # B1, B2, C1, C2 are per-port arrays (one port here)
        rows = re.findall(r"\{(\d+), ([01]), " + ", ".join([num] * 2 + [port] * 4) + r"\}",
                          body)
        seen = np.zeros(A.shape, dtype=bool)
        for i, two, a, b, B1, B2, C1, C2 in rows:
            i, two = int(i), two == "1"
            assert float(a) == A[i, i] and float(B1) == B[i] and float(C1) == C[i]
            seen[i, i] = True
            if two:
                assert float(b) == A[i, i + 1] == -A[i + 1, i] and A[i + 1, i + 1] == A[i, i]
                assert float(B2) == B[i + 1] and float(C2) == C[i + 1]
                seen[i:i + 2, i:i + 2] = True
        assert np.all(A[~seen] == 0.0) and seen.diagonal().all()
        # static_deflection and static_compliance are per-port arrays (one port here)
        w0, comp = re.search(r"\{" + num + r"\}, \{" + num + r"\}, " + num, body).groups()[:2]
        assert float(w0) == doc["static_deflection"] and float(comp) == doc["static_compliance"]
    assert seen_nominal == set(PADS)


def test_a_fit_not_in_modal_form_is_refused(params):
    from railtrack.errors import RailtrackError
    from railtrack.fmu.native import modal_blocks
    doc = dict(load_fit(params, "medium"))
    A = np.array(doc["A"])
    A[0, 3] = 1.0
    doc["A"] = A.tolist()
    with pytest.raises(RailtrackError, match="pad 'medium': A is not"):
        modal_blocks(doc)


def test_build_fmu_without_a_compiler_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    out = tmp_path / "out"
    assert cli_main(["build-fmu", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("railtrack: error: building the native FMU needs a C compiler")
    assert not list(out.glob("*.fmu"))   # native first: nothing half-built is left


