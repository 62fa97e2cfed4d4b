"""Fit time per pad variant, and evaluation cost of the fitted model against the analytical receptance.

    python benchmarks/bench_statespace.py
"""
import time

import numpy as np

from railtrack.track.equilibrium import equilibrium_of
from railtrack.statespace.fits import make_fit
from railtrack.frequency.receptance import rail_receptance
from railtrack.track.parameters import load_parameters


def best_of(fn, repeat=5):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main():
    p = load_parameters()
    f = np.geomspace(1, 5000, 20_000)
    print(f"{'pad':7s} {'fit s':>7s} {'order':>5s} {'analytical f/s':>15s} {'fitted f/s':>12s} "
          f"{'ratio':>6s}")
    for pad in ("soft", "medium", "stiff"):
        t_fit, (fit, _) = best_of(lambda: make_fit(p, pad), 2)
        eq = equilibrium_of(p, pad)
        t_an, _ = best_of(lambda: rail_receptance(p, pad, f, "causal", equilibrium=eq))
        t_ss, _ = best_of(lambda: fit.model.freqresp(f))
        print(f"{pad:7s} {t_fit:7.3f} {fit.model.order:5d} {f.size / t_an:15.4g} "
              f"{f.size / t_ss:12.4g} {t_an / t_ss:6.1f}")


if __name__ == "__main__":
    main()
