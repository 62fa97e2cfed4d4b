"""Receptance matrix of a bogie: batched over frequency, against a per-frequency loop and a
bare batched solve.

Two 100 kN wheels 2.5 m apart (medium pad, 6 nodes, 24×24 systems with 2 load cases).
Baselines in the same process: the same solver called once per frequency (what
vectorising saves) and ``numpy.linalg.solve`` of as many random 24×24 systems with 2
right-hand sides (the unavoidable linear algebra).

    python benchmarks/bench_multiwheel.py
"""
import numpy as np

from bench_receptance import best_of  # this folder is on sys.path when run as a script
from railtrack.frequency.multiwheel import bogie_equilibrium_of, bogie_receptance
from railtrack.track.parameters import load_parameters


def main():
    p = load_parameters()
    pos = [0.0, -2.5]
    eq = bogie_equilibrium_of(p, "medium", pos)
    rng = np.random.default_rng(0)
    n = 2000
    f = np.geomspace(1, 5000, n)
    size = 4 * (eq.boundaries.size + len(pos))
    M = rng.standard_normal((n, size, size)) + 1j * rng.standard_normal((n, size, size))
    M += 10 * np.eye(size)
    b = rng.standard_normal((n, size, 2)) + 0j
    t_vec = best_of(lambda: bogie_receptance(p, "medium", f, pos, equilibrium=eq), 5)
    t_loop = best_of(lambda: [bogie_receptance(p, "medium", [fi], pos, equilibrium=eq)
                              for fi in f[:200]], 2) * n / 200
    t_bare = best_of(lambda: np.linalg.solve(M, b), 5)
    print(f"{n} frequencies, {size}x{size} systems")
    print(f"batched:   {n / t_vec:10.4g} f/s")
    print(f"per-f loop: {n / t_loop:9.4g} f/s   (batched is {t_loop / t_vec:.1f}x faster)")
    print(f"bare solve: {n / t_bare:9.4g} f/s   (batched costs {t_vec / t_bare:.2f}x the bare solve)")


if __name__ == "__main__":
    main()
