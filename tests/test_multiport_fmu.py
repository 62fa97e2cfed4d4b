"""The multi-port track FMU (several wheels on one rail), built fresh, driven through fmpy:
its harmonic response against the analytical receptance matrix, its variables, its errors."""
import subprocess
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from railtrack.fmu.build import build_fmus
from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance, wheel_positions

X = wheel_positions(2, 2.5)  # the layout whose MIMO fit is stored in models/fits


@pytest.fixture(scope="module")
def fmu(tmp_path_factory):
    path = build_fmus(tmp_path_factory.mktemp("bogie_fmu"), positions=X)["python"]
    return path, read_model_description(str(path)), extract(str(path))


def _slave(fmu):
    _, md, folder = fmu
    s = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bogie")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s, {v.name: v.valueReference for v in md.modelVariables}


def test_variables_and_validation(fmu, params):
    path, md, _ = fmu
    names = {v.name: v for v in md.modelVariables}
    for j in (1, 2):
        assert names[f"contact_force[{j}]"].causality == "input"
        assert names[f"rail_displacement[{j}]"].causality == "output"
        assert names[f"rail_velocity[{j}]"].unit == "m/s"
        assert names[f"wheel_position[{j}]"].causality == "calculatedParameter"
    assert "contact_force" not in names
    assert [names[n].valueReference for n in ("contact_force[1]", "rail_displacement[1]",
                                              "rail_velocity[1]", "pad")] == [0, 1, 2, 3]
    assert validate_fmu(str(path)) == []
    s, vr = _slave(fmu)
    pos = s.getReal([vr["wheel_position[1]"], vr["wheel_position[2]"]])
    w0 = s.getReal([vr["static_deflection[1]"], vr["static_deflection[2]"]])
    s.terminate()
    s.freeInstance()
    eq = bogie_equilibrium_of(params, "medium", X)
    assert pos == [0.0, -2.5]
    np.testing.assert_allclose(w0, eq.w0, rtol=1e-12, atol=0)


def _harmonic(s, vr, f, port, amp=1e3, periods=14, per=256, loads=None):
    """Drive ``port`` with Q + amp cos(ωt) (the exact Taylor cubic at each step start; the
    other port held at its Q; ``loads``: the two ports' Q, default ``static_load``); the
    complex amplitude of both rail displacements per unit force, fitted over the last four
    periods."""
    Q = s.getReal([vr["static_load"]])[0]
    Qs = (Q, Q) if loads is None else tuple(loads)
    w = 2 * np.pi * f
    h = 1 / (f * per)
    cub = [vr[f"{n}[{k}]"] for n in ("contact_force", "contact_force_rate",
                                     "contact_force_rate2", "contact_force_rate3")
           for k in (1, 2)]
    out = [vr["rail_displacement[1]"], vr["rail_displacement[2]"]]
    n = periods * per
    y = np.empty((n, 2))
    for k in range(n):
        t = k * h
        c, sn = np.cos(w * t), np.sin(w * t)
        taylor = [amp * c, -amp * w * sn, -amp * w * w * c, amp * w ** 3 * sn]
        u = []
        for i, d in enumerate(taylor):
            u += [(Qs[q] if i == 0 else 0.0) + (d if port == q else 0.0) for q in (0, 1)]
        s.setReal(cub, u)
        s.doStep(t, h)
        y[k] = s.getReal(out)
    t = (np.arange(n) + 1) * h
    keep = slice(n - 4 * per, n)
    basis = np.column_stack([np.cos(w * t[keep]), np.sin(w * t[keep]), np.ones(4 * per)])
    coef = np.linalg.lstsq(basis, y[keep], rcond=None)[0]
    return (coef[0] - 1j * coef[1]) / amp  # response = Re(H amp e^{iωt})


def test_harmonic_response_matches_receptance_matrix(fmu, params):
    """Point and transfer receptance of the FMU (one port driven) against the receptance
    matrix of the piecewise-homogeneous track (transfer-matrix solve), 6-700 Hz."""
    freqs = np.array([6.0, 30.0, 110.0, 300.0, 700.0])
    eq = bogie_equilibrium_of(params, "medium", X)
    alpha = bogie_receptance(params, "medium", freqs, X, "causal", equilibrium=eq).alpha
    s, vr = _slave(fmu)
    worst = 0.0
    for i, f in enumerate(freqs):
        scale = np.abs(alpha[i]).max()
        for port in (0, 1):
            s.reset()
            s.setupExperiment(startTime=0.0)
            s.enterInitializationMode()
            s.exitInitializationMode()
            got = _harmonic(s, vr, f, port)
            err = np.abs(got - alpha[i][:, port]) / scale
            worst = max(worst, err.max())
            assert err.max() <= 0.01, (f, port, got, alpha[i][:, port], err)
    s.terminate()
    s.freeInstance()
    print(f"multi-port FMU vs receptance matrix: worst {worst:.2e} of the largest entry")


def test_layout_without_a_committed_fit_is_fitted_on_demand(tmp_path):
    """No committed MIMO fit for that layout: ``build-fmu`` fits it on demand (cached, checked:
    tests/test_fitcache.py) and builds the FMU, whose embedded fit is that layout's."""
    import json
    import zipfile
    res = subprocess.run([sys.executable, "-m", "railtrack.cli", "build-fmu", "--out",
                          str(tmp_path / "o"), "--positions", "0,-3.7"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    with zipfile.ZipFile(tmp_path / "o" / "RailTrack.fmu") as z:
        doc = json.loads(z.read("resources/railtrack_fits/bogie.json"))
    assert doc["positions"] == [0.0, -3.7] and all(doc["checks"]["passed"].values())


def _run(path, U, h):
    """Step an N-port FMU (fmpy) with the per-step Taylor cubics ``U`` (steps, 4, N)."""
    from railtrack.timedomain.cosim import TrackFMU
    track = TrackFMU(path)
    try:
        out = [np.concatenate(track.step_ports(k * h, h, u)) for k, u in enumerate(U)]
        vr = {v.name: v.valueReference for v in read_model_description(str(path)).modelVariables}
        names = sorted(vr)
    finally:
        track.close()
    return np.array(out), names


@pytest.fixture(scope="module")
def native_fmus(tmp_path_factory):
    return build_fmus(tmp_path_factory.mktemp("bogie_native"), positions=X,
                      kinds=("python", "native", "native3"))


def test_native_multiport_matches_python_multiport(native_fmus, params):
    """The C FMU (FMI 2.0) and the PythonFMU, two ports, random force cubics per step:
    the same rail displacements and velocities (two implementations of the exact step:
    closed form per modal block in C, eigen-decomposition in numpy)."""
    rng = np.random.default_rng(3)
    h, n = 1e-4, 300
    U = np.zeros((n, 4, 2))
    U[:, 0] = params.load + rng.normal(0, 2e4, (n, 2))
    U[:, 1] = rng.normal(0, 2e4 / h, (n, 2))
    U[:, 2] = rng.normal(0, 2e4 / h ** 2, (n, 2))
    U[:, 3] = rng.normal(0, 2e4 / h ** 3, (n, 2))
    py, names_py = _run(native_fmus["python"], U, h)
    c, names_c = _run(native_fmus["native"], U, h)
    for part, sl in (("displacement", slice(0, 2)), ("velocity", slice(2, 4))):
        a, b = py[:, sl], c[:, sl]
        if part == "displacement":
            a, b = a - a[0], b - b[0]  # the dynamic parts
        err = np.abs(a - b).max() / np.abs(a).max()
        assert err <= 1e-9, f"{part}: C vs Python {err:.2e}"
        print(f"{part}: C vs Python multi-port {err:.2e}")
    ports = [n for n in names_py if "[" in n and not n.startswith(("modal", "der("))]
    assert ports == [n for n in names_c if "[" in n and not n.startswith(("modal", "der("))]
    for kind in ("native", "native3"):
        assert validate_fmu(str(native_fmus[kind])) == [], kind


def test_cached_native_fmu_from_older_sources_is_rebuilt(tmp_path, monkeypatch, params):
    """``--fmu native`` with several wheels: the cached FMU of the layout built from other
    model sources (an upgraded railtrack) is rebuilt from the current ones, not refused; a
    file that is no railtrack FMU is still refused."""
    import zipfile
    from railtrack.errors import ParameterError
    from railtrack.fmu import build
    from railtrack.fmu.sources import built_from_current_sources
    from railtrack.timedomain.cosim_wheels import resolve_bogie_fmu
    monkeypatch.setattr(build, "default_out", lambda positions=None: tmp_path / "bogie")
    path = resolve_bogie_fmu(params, X, "native")
    assert built_from_current_sources(path)
    old = path.with_name("old.fmu")  # the same FMU with an older copy of the model source
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(old, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "sources/railtrack_model.c":
                data += b"\n/* an older model source */\n"
            dst.writestr(item, data)
    old.replace(path)
    assert not built_from_current_sources(path)
    assert resolve_bogie_fmu(params, X, "native") == path
    assert built_from_current_sources(path)
    path.write_bytes(b"not an FMU")
    with pytest.raises(ParameterError, match="not a multi-port FMU built by railtrack"):
        resolve_bogie_fmu(params, X, "native")
