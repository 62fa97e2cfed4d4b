"""Real-time factor of the coupled run through fmpy, per FMU kind, at the default scheme's
step for 1 % at 630 Hz, and where the time goes per step (FMI calls, master arithmetic).

Baselines in the same process: a track that does nothing (the master's own arithmetic), the
in-process model (numpy), and the midpoint scheme at its own 1 % step. ``RailTrack.fmu`` runs
with each export layer (PythonFMU's library and railtrack's own, ``railtrack.fmu.pyexport``);
the last lines give each one's hermite step against the native FMU's in the same run.

Then (issue 25) the one-wheel ``simulate`` command (native FMU, random roughness at 160 km/h,
10 s, the chosen step 2e-4 s) broken down: the loop (FMI calls and master), the roughness
synthesis, the output, and the whole command beyond start-up, each with the compiled master
(:mod:`railtrack.timedomain.compiled`) and with the Python loop measured in the same run as
the baseline; then the real-time factor of one, two and four wheels (2.5 m apart), and
where the time of the four-wheel command goes (step choice, FMU, roughness, loop, CSV, the
rest by difference).

    python benchmarks/bench_cosim.py [--issue25-only]
"""
import contextlib
import io
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from railtrack.timedomain import stepmap
from railtrack.timedomain.cosim import InProcessTrack, TrackFMU, ensure_fmu, simulate
from railtrack.timedomain.excitation import harmonic_roughness
from railtrack.statespace.fits import load_fit, model_of
from railtrack.fmu.build import build_fmu
from railtrack.track.hertz import contact_stiffness
from railtrack.track.parameters import load_parameters

DURATION = 1.0


class StaticTrack:
    """A track that does nothing (rigid rail, free state save/restore): the master's cost."""

    cubic = stateful = True
    pad = "medium"

    def __init__(self, w0, load):
        self.w0, self.static_load = w0, load

    def step(self, t, h, force, rate=0.0, rate2=0.0, rate3=0.0):
        return self.w0, 0.0

    def checkpoint(self):
        pass

    rollback = to_equilibrium = close = checkpoint


def best_wall(make_track, params, h, scheme, repeat=3):
    """Best wall time (s) of the stepping loop over ``repeat`` runs (the machine is shared)."""
    best = float("inf")
    for _ in range(repeat):
        track = make_track()
        r = simulate(track, params, harmonic_roughness(1e-6, 200.0), DURATION, h, scheme,
                     guard=False)
        track.close()
        best = min(best, r.wall_time)
    return best


def main():
    p = load_parameters()
    model = (model_of(load_fit(p, "medium")), p.wheel_mass,
             float(contact_stiffness(p.contact_constant, p.load)))
    h = stepmap.largest_step(*model, "hermite", 630.0)
    h_mid = stepmap.largest_step(*model, "midpoint", 630.0)
    inproc = InProcessTrack(p, "medium")
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        kinds = {"python": ensure_fmu(p, build_fmu(Path(tmp) / "pf", export="pythonfmu")),
                 "python (railtrack export)": ensure_fmu(p, build_fmu(Path(tmp) / "rt",
                                                                      export="railtrack"))}
        try:
            from railtrack.fmu.build import build_fmus
            kinds["native"] = build_fmus(tmp, p.source, kinds=("native",))["native"]
        except ImportError:
            print("(native FMU not available in this build)")
        for kind, path in kinds.items():
            rows[f"{kind} FMU, hermite"] = (h, best_wall(lambda: TrackFMU(path, "medium"), p,
                                                         h, "hermite"))
            rows[f"{kind} FMU, midpoint"] = (h_mid, best_wall(
                lambda: TrackFMU(path, "medium"), p, h_mid, "midpoint", repeat=1))
    rows["in-process numpy, hermite"] = (h, best_wall(lambda: InProcessTrack(p, "medium"), p,
                                                      h, "hermite"))
    rows["no track (master only), hermite"] = (h, best_wall(
        lambda: StaticTrack(inproc.w0, inproc.static_load), p, h, "hermite"))
    print(f"default scheme hermite, 1 % at 630 Hz: h = {h:g} s; midpoint needs {h_mid:g} s")
    print(f"| run | step (s) | real-time factor | us/step |")
    print("|---|---|---|---|")
    for name, (hh, wall) in rows.items():
        print(f"| {name} | {hh:g} | {DURATION / wall:.1f} | {wall / (DURATION / hh) * 1e6:.1f} |")
    master = rows["no track (master only), hermite"][1] / (DURATION / h)
    print("per step, hermite (2 doSteps with set/get, getFMUstate + freeFMUstate, setFMUstate):")
    print(f"  master arithmetic (Newton, wheel, bookkeeping): {master * 1e6:.1f} us")
    for kind in kinds:
        total = rows[f"{kind} FMU, hermite"][1] / (DURATION / h)
        print(f"  {kind} FMU: FMI calls {(total - master) * 1e6:.1f} us, total {total * 1e6:.1f} us")
    if "native" in kinds:
        native = rows["native FMU, hermite"][1]
        for kind in kinds:
            if kind != "native":
                print(f"  {kind} FMU / native FMU, hermite: "
                      f"{rows[f'{kind} FMU, hermite'][1] / native:.2f}")




# --- issue 25: the simulate command at 20x real time, one wheel and a bogie --------------------

def _best(fn, repeat=3):
    """Best wall time (s) of ``fn()`` over ``repeat`` calls (the machine is shared)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _command(argv, master):
    """Wall time (s) of ``railtrack`` ``argv`` in this process, beyond start-up: the modules
    imported and the FMU and the master built by a first run; the step maps a new process
    would compute (:data:`railtrack.timedomain.stepmap._MAPS`) forgotten before each run."""
    from railtrack.cli import main
    from railtrack.timedomain.compiled import MASTER_ENV
    old = os.environ.get(MASTER_ENV)
    os.environ[MASTER_ENV] = master
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            main(argv)

            def once():
                stepmap._MAPS.clear()
                main(argv)
            return _best(once)
    finally:
        if old is None:
            os.environ.pop(MASTER_ENV)
        else:
            os.environ[MASTER_ENV] = old


def issue25(duration=10.0, kmh=160.0):
    """One wheel (native FMU, random roughness at ``kmh``, ``duration`` s, the chosen step):
    where the time goes, compiled master against the Python loop; then 1, 2, 4 wheels."""
    from railtrack.frequency.roughness import named_spectrum
    from railtrack.timedomain.compiled import write_csv
    from railtrack.timedomain.cosim import open_track_fmu, resolve_fmu
    from railtrack.timedomain.cosim_wheels import resolve_bogie_fmu, simulate_wheels
    from railtrack.timedomain.excitation import _ramped, random_roughness
    p = load_parameters()
    speed = kmh / 3.6
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "s.csv")
        argv = ["simulate", "--pad", "medium", "--fmu", "native", "--roughness", "random",
                "--speed", f"{kmh:g}", "--duration", f"{duration:g}", "--out", out, "--json"]
        whole = {m: _command(argv, m) for m in ("auto", "python")}
        whole_n = {N: _command(argv[:-2] + [str(Path(tmp) / f"w{N}.csv"), "--json", "--wheels",
                                            str(N), "--spacing", "2.5"], "auto")
                   for N in (2, 4)}
        h = 2e-4
        n = int(round(duration / h))
        rough = random_roughness(named_spectrum("parameter-set", p), speed, n * h, 20.0,
                                 1000.0, 0)
        nodes = np.arange(n + 1) * h
        t_rough = _best(lambda: _ramped(rough, 0.05)(nodes))
        loops = {}
        for m in ("auto", "python"):
            def run():
                track = open_track_fmu(p, lambda: resolve_fmu(p, "native"), "medium")
                try:
                    loops[m] = simulate(track, p, rough, duration, h, master=m, ramp=0.05)
                finally:
                    track.close()
            _best(run)
        data = np.column_stack(list(loops["auto"].columns().values()))
        t_csv = _best(lambda: write_csv(out, data, "h"))
        t_savetxt = _best(lambda: np.savetxt(out, data, delimiter=",", header="h",
                                             comments="", fmt="%.12g"), 1)
    loop_c = loops["auto"].wall_time - t_rough  # wall_time holds the roughness synthesis
    loop_py = loops["python"].wall_time - t_rough
    print(f"\none wheel, native FMU, random roughness at {kmh:g} km/h, {duration:g} s, "
          f"step {h:g} s ({n} steps), best of 3:")
    print("| part | compiled master (s) | Python loop, baseline (s) | ratio |")
    print("|---|---|---|---|")
    print(f"| loop: FMI calls and master | {loop_c:.3f} ({loop_c / n * 1e6:.2f} us/step) | "
          f"{loop_py:.3f} ({loop_py / n * 1e6:.2f} us/step) | {loop_py / loop_c:.1f} |")
    print(f"| roughness synthesis (inverse FFT, r and r') | {t_rough:.3f} | {t_rough:.3f} | 1 |")
    print(f"| output: CSV of {data.shape[0]} rows | {t_csv:.3f} | {t_savetxt:.3f} (numpy.savetxt)"
          f" | {t_savetxt / t_csv:.1f} |")
    print(f"| whole simulate command beyond start-up | {whole['auto']:.3f} "
          f"({duration / whole['auto']:.1f}x real time) | {whole['python']:.3f} "
          f"({duration / whole['python']:.1f}x) | {whole['python'] / whole['auto']:.1f} |")
    print("\nreal-time factor of the coupled run (loop incl. roughness), several wheels:")
    print("| wheels | compiled | Python loop (baseline) | ratio |")
    print("|---|---|---|---|")
    print(f"| 1 | {duration / loops['auto'].wall_time:.1f} | "
          f"{duration / loops['python'].wall_time:.1f} | "
          f"{loops['python'].wall_time / loops['auto'].wall_time:.1f} |")
    for N in (2, 4):
        x = [0.0 - 2.5 * j for j in range(N)]
        try:
            path = resolve_bogie_fmu(p, x, "native")
        except Exception as exc:  # no fit for the layout in this build
            print(f"| {N} | n/a ({exc}) | | |")
            continue
        walls = {}
        for m, dur in (("auto", duration), ("python", min(duration, 1.0))):
            def run():
                track = TrackFMU(path, "medium")
                try:
                    walls[m] = simulate_wheels(track, p, rough, dur, h, speed, ramp=0.05,
                                               master=m).wall_time / dur
                finally:
                    track.close()
            _best(run, 3 if m == "auto" else 1)
        print(f"| {N} | {1 / walls['auto']:.1f} | {1 / walls['python']:.2f} (1 s run) | "
              f"{walls['python'] / walls['auto']:.0f} |")
    print("\nwhole simulate command beyond start-up, compiled master, at the chosen step:")
    print("| wheels | s | real-time factor | / one wheel's command |")
    print("|---|---|---|---|")
    for N, wall in ((1, whole["auto"]), *whole_n.items()):
        print(f"| {N} | {wall:.3f} | {duration / wall:.1f} | {wall / whole['auto']:.2f} |")
    breakdown(4, duration, kmh)


def _parts():
    """``(owner, name, label, factory)`` of the parts of the several-wheel ``simulate``
    command, each looked up where the command calls it; ``factory``: what it returns is
    timed (the compiled steps, the roughness at the nodes)."""
    from railtrack.cli import checks
    from railtrack.timedomain import compiled, cosim, cosim_wheels, tracks
    return ((cosim_wheels, "check_step_wheels", "step choice and guard rails (N-wheel step "
             "maps)", False),
            (cosim, "open_track_fmu", "FMU unpacked and instantiated", False),
            (cosim_wheels, "_delayed_roughness", "roughness of every wheel at the nodes", True),
            (compiled, "wheels_master", "loop: FMI calls and master (compiled)", True),
            (checks, "check_rail_deflection", "rail deflection check", False),
            (compiled, "write_csv", "output: CSV", False),
            (tracks.TrackFMU, "close", "FMU freed, unpacked files removed", False))


def breakdown(N, duration, kmh, repeat=5):
    """Where the time of the ``N``-wheel command goes, best of ``repeat`` per part: each part
    of :func:`_parts` timed where the command calls it, the rest (parsing, parameters,
    identification, sidecar, ...) by difference."""
    from railtrack.cli import main
    spent, saved = {}, []

    def timed(label, fn):
        def run(*a, **k):
            t0 = time.perf_counter()
            try:
                return fn(*a, **k)
            finally:
                spent[label] = spent.get(label, 0.0) + time.perf_counter() - t0
        return run

    def made(label, fn):  # a factory whose product is timed
        def make(*a, **k):
            got = fn(*a, **k)
            if isinstance(got, tuple):  # wheels_master: (factory of the loop, note)
                return ((lambda *b, **c: timed(label, got[0](*b, **c))) if got[0] else None,
                        *got[1:])
            return timed(label, got)
        return make

    for owner, name, label, factory in _parts():
        fn = getattr(owner, name)
        saved.append((owner, name, fn))
        setattr(owner, name, made(label, fn) if factory else timed(label, fn))
    best = {}
    try:
        with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(
                io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            argv = ["simulate", "--pad", "medium", "--fmu", "native", "--roughness", "random",
                    "--speed", f"{kmh:g}", "--duration", f"{duration:g}", "--out",
                    str(Path(tmp) / "b.csv"), "--json", "--wheels", str(N), "--spacing", "2.5"]
            main(argv)
            for _ in range(repeat):
                stepmap._MAPS.clear()
                spent.clear()
                t0 = time.perf_counter()
                main(argv)
                spent["whole"] = time.perf_counter() - t0
                spent["rest (parsing, parameters, sidecar, ...)"] = spent["whole"] - sum(
                    v for k, v in spent.items() if k != "whole")
                for k, v in spent.items():
                    best[k] = min(best.get(k, v), v)
    finally:
        for owner, name, fn in saved:
            setattr(owner, name, fn)
    print(f"\n{N} wheels, whole command beyond start-up, where the time goes (best of "
          f"{repeat} per part):")
    print("| part | s | share |")
    print("|---|---|---|")
    for k, v in best.items():
        if k != "whole":
            print(f"| {k} | {v:.4f} | {v / best['whole']:.0%} |")
    print(f"| whole command | {best['whole']:.3f} | {duration / best['whole']:.1f}x real "
          "time |")


if __name__ == "__main__":
    if "--issue25-only" not in sys.argv:
        main()
    issue25()
