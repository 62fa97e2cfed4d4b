"""Real-time factor of the coupled run at h = 1e-5 s, against an in-process loop of the
same fitted model and wheel without the FMU, and where the time goes.

    python benchmarks/bench_cosim.py
"""
import tempfile

from railtrack.cosim import InProcessTrack, TrackFMU, ensure_fmu, simulate
from railtrack.excitation import harmonic_roughness
from railtrack.fmu import build_fmu
from railtrack.track import load_parameters

H, DURATION = 1e-5, 1.0


class StaticTrack:
    """A track that does nothing: what the master's own arithmetic costs."""

    def __init__(self, w0, load):
        self.w0, self.static_load = w0, load

    def step(self, t, h, force):
        return self.w0, 0.0

    def close(self):
        pass


def run(make_track, params, repeat=3):
    """Best wall time of the stepping loop over ``repeat`` runs (the machine is shared)."""
    best = float("inf")
    for _ in range(repeat):
        track = make_track()
        r = simulate(track, params, harmonic_roughness(1e-6, 200.0), DURATION, H)
        track.close()
        best = min(best, r.wall_time)
    return best


def main():
    p = load_parameters()
    with tempfile.TemporaryDirectory() as tmp:
        fmu = ensure_fmu(p, build_fmu(tmp))
        t_fmu = run(lambda: TrackFMU(fmu, "medium"), p)
    inproc = InProcessTrack(p, "medium")
    t_np = run(lambda: InProcessTrack(p, "medium"), p)
    t_master = run(lambda: StaticTrack(inproc.w0, inproc.static_load), p)
    steps = DURATION / H
    print(f"coupled run through the FMU:  real-time factor {DURATION / t_fmu:6.2f} "
          f"({t_fmu / steps * 1e6:5.1f} us/step)")
    print(f"in-process model, no FMU:     real-time factor {DURATION / t_np:6.2f} "
          f"({t_np / steps * 1e6:5.1f} us/step)")
    print(f"ratio FMU / in-process:       {t_fmu / t_np:6.2f}")
    print("where the time goes per step (FMU run):")
    print(f"  master (wheel, Hertz, bookkeeping): {t_master / steps * 1e6:5.1f} us")
    print(f"  model arithmetic (in-process - master): {(t_np - t_master) / steps * 1e6:5.1f} us")
    print(f"  FMU call overhead (FMU - in-process):   {(t_fmu - t_np) / steps * 1e6:5.1f} us")


if __name__ == "__main__":
    main()
