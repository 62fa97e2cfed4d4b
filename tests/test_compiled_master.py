"""The compiled master (``railtrack.timedomain.compiled``) against the Python loop it replaces.

The reference is the hermite scheme's Python loop (``simulate(..., master="python")``) on the
same native FMU: every column of the run and every metadata entry must agree. Measured: the
two paths agree bitwise (difference 0) for random roughness, contact loss with impacts, and
rows every few steps; the tolerance is 8 ulps of each column's largest value (a compiler or
libm that rounds ``pow`` differently stays inside it). The CSV formatter is checked against
Python's own ``"%.12g" %`` (what ``numpy.savetxt`` writes) on values chosen to be hard:
rounding ties, values just below a decade, subnormals, signed zeros, infinities and NaN.
"""
import ctypes
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from cli_run import run
from railtrack.frequency.roughness import named_spectrum
from railtrack.timedomain import compiled
from railtrack.timedomain.cosim import TrackFMU, simulate
from railtrack.timedomain.excitation import Defect, harmonic_roughness, random_roughness

TOL = 8 * np.finfo(float).eps  # relative to each column's largest magnitude; measured 0


@pytest.fixture(scope="module")
def lib():
    got, why = compiled.library()
    if got is None and ("no C compiler" in why or "only" in why):
        pytest.skip(f"no compiled master here: {why}")
    assert got is not None, why  # a compiler that fails to build it is a defect
    return got


@pytest.fixture(scope="module")
def native(tmp_path_factory, params):
    from railtrack.fmu import build
    if not hasattr(build, "build_fmus"):
        pytest.skip("native FMUs not available in this build")
    return build.build_fmus(tmp_path_factory.mktemp("native"), params.source,
                            kinds=("native",))["native"]


def both(native, params, rough, duration, **kw):
    runs = {}
    for master in ("python", "auto"):
        track = TrackFMU(native, "medium")
        try:
            runs[master] = simulate(track, params, rough, duration, 2e-4, "hermite",
                                    master=master, **kw)
        finally:
            track.close()
    return runs["python"], runs["auto"]


def assert_same(ref, new):
    for name, col in ref.columns().items():
        got = new.columns()[name]
        assert got.shape == col.shape, name
        scale = float(np.max(np.abs(col))) or 1.0
        assert np.max(np.abs(got.astype(float) - col)) <= TOL * scale, name
    assert ref.meta["master"] == "python" and new.meta["master"] == "compiled"
    assert ref.meta["compiled_steps"] == 0 and new.meta["compiled_steps"] > 0
    skip = {"master", "master_note", "compiled_steps"}
    assert {k: v for k, v in ref.meta.items() if k not in skip} == \
        {k: v for k, v in new.meta.items() if k not in skip}


def test_random_roughness_at_160_kmh(lib, native, params):
    """The issue's case (random roughness, 160 km/h, the chosen step 2e-4 s), 1 s."""
    speed = 160 / 3.6
    rough = random_roughness(named_spectrum("parameter-set", params), speed, 1.0, 20.0,
                             1000.0, 3)
    ref, new = both(native, params, rough, 1.0, ramp=0.05)
    assert not ref.meta["contact_lost"]  # every step regular: all of them compiled
    assert_same(ref, new)
    assert new.meta["compiled_steps"] == new.meta["steps"]


def test_contact_loss_and_impacts(lib, native, params):
    """Steps halved at contact loss and recontact go back to Python and return: the same
    events at the same times, the same rows, rows every 3 steps."""
    ref, new = both(native, params, harmonic_roughness(2e-4, 300.0), 0.1,
                    output_interval=6e-4)
    assert ref.meta["contact_lost"] and len(ref.meta["contact_events"]) > 10
    assert ref.contact_lost.any()
    assert_same(ref, new)


def test_wheel_flat(lib, native, params):
    flat = Defect("flat", 2e-4, 0.05, 160 / 3.6, wheel_radius=params.wheel_radius)
    ref, new = both(native, params, flat, 0.12)
    assert_same(ref, new)


def hard_values(rng, n):
    """Values whose ``%.12g`` is easy to get wrong."""
    k = rng.integers(0, 12, n)
    return np.concatenate([
        rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n),
        rng.standard_normal(n) * 10.0 ** rng.integers(-320, 300, n),  # beyond 1e±22, subnormal
        np.round(rng.standard_normal(n) * 1e6 * 10.0 ** k) / 10.0 ** k,  # short decimals
        (rng.integers(0, 10 ** 12, n) + 0.5) * 10.0 ** rng.integers(-15, 5, n),  # ties
        np.nextafter(10.0 ** rng.integers(-10, 15, n), rng.choice([-np.inf, np.inf], n)),
        10.0 ** rng.integers(-10, 15, n) * (1 - 5e-13 * rng.random(n)),  # just below a decade
        rng.integers(-10 ** 13, 10 ** 13, n).astype(float),
        [0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, 2.5, 0.5, 1e-5, 1e16, 1e-4]])


def test_csv_as_python_formats_it(lib, tmp_path):
    rng = np.random.default_rng(7)
    data = hard_values(rng, 30000)
    data = np.concatenate([data, np.zeros(-data.size % 8)]).reshape(-1, 8)
    want = tmp_path / "want.csv"
    np.savetxt(want, data, delimiter=",", header="a,b", comments="", fmt="%.12g")
    got = tmp_path / "got.csv"
    compiled.write_csv(got, data, "a,b", block=1000)
    assert got.read_bytes() == want.read_bytes()


def test_without_a_compiler_the_python_loop_runs(native, params, monkeypatch, tmp_path):
    monkeypatch.setattr(compiled, "_LIB", {})
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    lib, why = compiled.library(tmp_path)
    assert lib is None and "no C compiler" in why
    track = TrackFMU(native, "medium")
    try:
        r = simulate(track, params, harmonic_roughness(1e-6, 200.0), 0.01, 2e-4)
    finally:
        track.close()
    assert r.meta["master"] == "python" and "no C compiler" in r.meta["master_note"]
    data = np.column_stack([r.time, r.contact_force])
    compiled.write_csv(tmp_path / "a.csv", data, "t,F")  # numpy.savetxt, the same bytes
    np.savetxt(tmp_path / "b.csv", data, delimiter=",", header="t,F", comments="",
               fmt="%.12g")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_a_damaged_cached_library_is_rebuilt(lib, monkeypatch, tmp_path):
    """A truncated cache entry (a build killed half way, a full disk) is rebuilt, not loaded.
    (A new folder: the loader would hand back a library of the same path loaded before.)"""
    monkeypatch.setattr(compiled, "_LIB", {})
    cached = compiled._target(tmp_path)[0]
    cached.write_bytes(b"\x7fELF truncated")
    again, why = compiled.library(tmp_path)
    assert again is not None, why
    assert cached.stat().st_size > 1000 and cached.read_bytes()[:4] == b"\x7fELF"
    assert bytes(compiled.format_csv(np.array([[0.1, 2.0]]), again)) == b"0.1,2\n"


def test_simulate_random_with_the_chosen_step(lib, capsys, tmp_path, params):
    """``simulate --roughness random`` without ``--step``: the roughness is made again for
    the chosen step, which once refused the command (--defect 'given'); the compiled master
    runs it."""
    out = tmp_path / "s.csv"
    code, stdout, err = run(capsys, "simulate", "--pad", "medium", "--fmu", "native",
                            "--roughness", "random", "--duration", "0.05", "--out", str(out),
                            "--json")
    assert code == 0, err
    meta = json.loads(out.with_suffix(".json").read_text())
    assert json.loads(stdout)["step_chosen"] and meta["master"] == "compiled"
    # the rows are the chosen step's, and C took every one of them
    t = np.loadtxt(out, delimiter=",", skiprows=1, usecols=0)
    steps = int(round(0.05 / meta["step"]))
    assert t.size == steps + 1 and np.allclose(np.diff(t), meta["step"], rtol=1e-9)
    assert meta["compiled_steps"] == steps


# --- several wheels: the compiled steps with every wheel on the rail -----------------------

WTOL = 1e-13  # relative to each column's largest magnitude; measured 4e-14 (rail velocity)


@pytest.fixture(scope="module")
def bogie_native(tmp_path_factory, params):
    from railtrack.fmu import build
    if not hasattr(build, "build_fmus"):
        pytest.skip("native FMUs not available in this build")
    return build.build_fmus(tmp_path_factory.mktemp("bogie"), params.source, ("native",),
                            [0.0, -2.5])["native"]


def both_wheels(path, params, rough, duration, **kw):
    from railtrack.timedomain.cosim_wheels import simulate_wheels
    runs = {}
    for master in ("python", "auto"):
        track = TrackFMU(path, "medium")
        try:
            runs[master] = simulate_wheels(track, params, rough, duration, 2e-4, 160 / 3.6,
                                           master=master, **kw)
        finally:
            track.close()
    return runs["python"], runs["auto"]


def assert_close(ref, new, tol):
    for name, col in ref.columns().items():
        got = new.columns()[name]
        assert got.shape == col.shape, name
        scale = float(np.max(np.abs(col))) or 1.0
        assert np.max(np.abs(got.astype(float) - col)) <= tol * scale, name
    assert ref.meta["master"] == "python" and new.meta["master"] == "compiled"
    for key, value in ref.meta.items():
        if key in ("max_contact_force", "min_contact_force"):
            assert new.meta[key] == pytest.approx(value, rel=0, abs=tol * ref.meta["static_load"])
        elif key not in ("master", "master_note", "compiled_steps"):
            assert new.meta[key] == value, key
    assert ref.meta["compiled_steps"] == 0 and new.meta["compiled_steps"] > 0


def test_two_wheels_random_roughness(lib, bogie_native, params):
    rough = random_roughness(named_spectrum("parameter-set", params), 160 / 3.6, 0.25, 20.0,
                             1000.0, 5)
    ref, new = both_wheels(bogie_native, params, rough, 0.25, ramp=0.05)
    assert not ref.meta["contact_lost"]
    assert_close(ref, new, WTOL)
    assert new.meta["compiled_steps"] == new.meta["steps"]  # every wheel on the rail throughout


def test_two_wheels_near_loss_and_a_step_handed_back(lib, bogie_native, params):
    """Near loss of contact (down to 2 % of the static load): the compiled steps agree. A step
    the compiled loop does not take goes to Python: at 1.9e-4 m today's N-wheel solve fails
    at the loss of contact (a known limit of the active set, docs/time-domain.md), and
    both paths stop there with the same error."""
    ref, new = both_wheels(bogie_native, params, harmonic_roughness(1.85e-4, 300.0), 0.05,
                           output_interval=4e-4)
    assert ref.meta["min_contact_force"] < 0.02 * params.load
    assert_close(ref, new, WTOL)
    from railtrack.errors import RailtrackError
    from railtrack.timedomain.cosim_wheels import simulate_wheels
    errors = []
    for master in ("python", "auto"):
        track = TrackFMU(bogie_native, "medium")
        try:
            with pytest.raises(RailtrackError) as exc:
                simulate_wheels(track, params, harmonic_roughness(1.9e-4, 300.0), 0.05, 2e-4,
                                160 / 3.6, master=master)
        finally:
            track.close()
        errors.append(str(exc.value))
    assert "did not converge" in errors[0] and errors[1] == errors[0]


@pytest.mark.skipif(not shutil.which("valgrind"), reason="valgrind not installed (.ci/run "
                    "installs it)")
def test_the_compiled_loops_are_valgrind_clean(lib, params, tmp_path):
    """Both loops and the formatter linked into a small C host on a rigid stand-in track
    (tests/c_host/master_host.c): no memory error, no leak; the wheel at rest under its
    load stays there (every step regular, the force the static load to 1e-12)."""
    from railtrack.timedomain.cosim_wheels import _Maps
    from railtrack.timedomain.schemes import _HermiteStep
    h, M, Q, C_c = 2e-4, params.wheel_mass, params.load, params.contact_constant
    k = _HermiteStep(np.zeros((2, 4)), h, M)
    E, Bc = 1.5 * k.e * C_c, 1.5 * k.b * C_c
    one = [h, Q, C_c, (Q / C_c) ** (2 / 3), 1e-3, k.a, k.b, k.c, k.e, E, Bc,
           C_c * (k.a * E - Bc * k.c), -(k.a * C_c + E), *k.kd0, *k.kv0, *k.T0[2], *k.T0[3],
           *k.T1[2], *k.T1[3], *k.Wu, *k.Wv]
    mp = _Maps(np.zeros((4, 8)), h, M, 2)
    two = [*mp.L0.ravel(), *mp.L1.ravel(), *mp.T0.ravel(), *mp.T1.ravel(), *mp.Wu, *mp.Wv,
           h, Q, C_c, (Q / C_c) ** (2 / 3), 1e-3]
    exe = tmp_path / "master_host"
    src = Path(__file__).parent / "c_host" / "master_host.c"
    subprocess.run(["cc", "-std=c99", "-g", "-O1", "-Wall", "-Wextra", "-Werror",
                    "-ffp-contract=off", f"-I{compiled.MASTER_SOURCE.parent}", str(src),
                    str(compiled.MASTER_SOURCE), "-o", str(exe), "-lm"], check=True,
                   capture_output=True, text=True)
    res = subprocess.run(["valgrind", "--error-exitcode=3", "--leak-check=full",
                          "--errors-for-leak-kinds=definite,indirect,possible", str(exe),
                          *map(repr, one + two)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and "ERROR SUMMARY: 0 errors" in res.stderr, res.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in res.stdout.splitlines())
    steps, force = lines["one"].split()
    assert int(steps) == 2000 and abs(float(force) / Q - 1) <= 1e-12
    steps, *forces = lines["two"].split()
    assert int(steps) == 2000 and all(abs(float(x) / Q - 1) <= 1e-12 for x in forces)
    assert int(lines["csv"]) > 0


def test_ctypes_structures_match_the_header(tmp_path):
    """The ctypes mirrors of the master's structures (``compiled._Fmu``, ``_Hermite``,
    ``_Wheels``, ``_Error``) against ``railtrack_master.h``, compiled: every field's offset
    and each structure's size as the C compiler lays them out."""
    mirrors = {"rt_fmu": compiled._Fmu, "rt_hermite": compiled._Hermite,
               "rt_wheels": compiled._Wheels, "rt_error": compiled._Error}
    lines = [f'printf("{c} sizeof %zu\\n", sizeof({c}));' for c in mirrors]
    lines += [f'printf("{c} {name} %zu\\n", offsetof({c}, {name}));'
              for c, py in mirrors.items() for name, _ in py._fields_]
    src = tmp_path / "layout.c"
    src.write_text("#include <stddef.h>\n#include <stdio.h>\n#include \"railtrack_master.h\"\n"
                   "int main(void)\n{\n" + "\n".join(lines) + "\nreturn 0;\n}\n")
    exe = tmp_path / "layout"
    subprocess.run(["cc", "-std=c99", f"-I{compiled.MASTER_SOURCE.parent}", str(src), "-o",
                    str(exe)], check=True, capture_output=True, text=True)
    got = dict(line.rsplit(" ", 1) for line in subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True).stdout.splitlines())
    want = {f"{c} sizeof": str(ctypes.sizeof(py)) for c, py in mirrors.items()}
    want.update({f"{c} {name}": str(getattr(py, name).offset)
                 for c, py in mirrors.items() for name, _ in py._fields_})
    assert got == want
