"""Frequencies per second of the nonhomogeneous receptance, against a bare batched solve.

The baseline is ``numpy.linalg.solve`` of as many random 10×10 complex systems, run
in the same process: the ratio is what assembling the systems and evaluating the
solution costs on top of the unavoidable linear algebra. Goal: within 3×.

    python benchmarks/bench_receptance.py
"""
import time

import numpy as np

from railtrack.track.equilibrium import equilibrium_of
from railtrack.frequency.receptance import rail_receptance
from railtrack.track.parameters import load_parameters


def best_of(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main():
    p = load_parameters()
    eq = equilibrium_of(p, "medium")
    rng = np.random.default_rng(0)
    print(f"{'n freq':>8s} {'receptance f/s':>15s} {'bare solve f/s':>15s} {'ratio':>6s}")
    for n in (2000, 200_000):
        f = np.geomspace(1, 5000, n)
        M = rng.standard_normal((n, 10, 10)) + 1j * rng.standard_normal((n, 10, 10))
        M += 10 * np.eye(10)
        b = rng.standard_normal((n, 10, 1)) + 0j
        repeat = 5 if n < 10_000 else 2
        t_rec = best_of(lambda: rail_receptance(p, "medium", f, equilibrium=eq), repeat)
        t_bare = best_of(lambda: np.linalg.solve(M, b), repeat)
        print(f"{n:8d} {n / t_rec:15.4g} {n / t_bare:15.4g} {t_rec / t_bare:6.2f}")


if __name__ == "__main__":
    main()
