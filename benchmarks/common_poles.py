"""Trial: one set of poles for every grid load of a pad (models/load_fits), residues per load.

Relaxed vector fitting with shared poles (the pole-identification step stacks, per load,
the rows of the QR factor that involve only the common σ residues), then residues per
grid load by least squares with the weights of :func:`railtrack.statespace.siso.fit_receptance`.
With common poles a blend of two loads is one model of the same order (only ``C``
changes), and a load-scheduled model runs a single state vector. Reported per order:
the max relative error over 6–700 Hz at the grid loads and, for the blend of residues,
at the midpoints (in the blend coordinate) between grid loads, and how many per-load
models pass the exact passivity test.

    python benchmarks/common_poles.py [pad ...]
"""
import sys

import numpy as np

from railtrack.statespace.loadfits import LoadFits, _equilibrium, read_load_fits
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.siso import _basis, _model, _ri, _split, _stable, passivity
from railtrack.track.parameters import load_parameters

F_FIT = np.concatenate([[1e-3], np.geomspace(1, 5000, 500)])
F_EVAL = np.geomspace(6, 700, 600)


def _weights(H):
    w = 1 / np.abs(H) * np.where((F_FIT >= 6) & (F_FIT <= 700), 4.0, 1.0)
    w[0] *= 10
    return w


def common_poles(H, n_pairs, n_real, iters=20):
    """Shared stable poles for the responses ``H`` (k, len(F_FIT))."""
    s = 2j * np.pi * F_FIT
    om = np.abs(s.imag[1:])
    lo, hi = np.quantile(om, 0.02), om.max()
    b = np.geomspace(lo, hi, n_pairs)
    poles = np.concatenate([-b / 100 + 1j * b, -b / 100 - 1j * b, -np.geomspace(lo, hi, n_real)])
    for _ in range(iters):
        real, cplx = _split(poles)
        Phi = _basis(s, real, cplx)
        m = Phi.shape[1]
        rows, rhs = [], []
        for Hk in H:
            Hn = Hk / np.max(np.abs(Hk))
            w = _weights(Hn)
            M = _ri(np.hstack([Phi, -Hn[:, None] * Phi]) * w[:, None])
            Q, R = np.linalg.qr(M)
            rows.append(R[m:, m:])
            rhs.append((Q.T @ np.concatenate([(Hn * w).real, (Hn * w).imag]))[m:])
        ct, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
        sig = _model(real, cplx, ct)
        poles = _stable(np.linalg.eigvals(sig.A - np.outer(sig.B, sig.C)))
    return _split(poles)


def residues(real, cplx, Hk):
    Phi = _basis(2j * np.pi * F_FIT, real, cplx)
    w = _weights(Hk)
    x, *_ = np.linalg.lstsq(_ri(Phi * w[:, None]), np.concatenate([(Hk * w).real, (Hk * w).imag]),
                            rcond=None)
    return x


def main(pads):
    params = load_parameters()
    for pad in pads:
        fl = LoadFits.from_document(read_load_fits(params, pad))
        loads = fl.loads

        def alpha(F, f):
            return rail_receptance(params, pad, f, "causal",
                                   equilibrium=_equilibrium(params, pad, F)).alpha

        H = np.array([alpha(F, F_FIT) for F in loads])
        He = np.array([alpha(F, F_EVAL) for F in loads])
        mids = [fl.origins[j] + ((np.sqrt(loads[j] - fl.origins[j])
                                  + np.sqrt(loads[j + 1] - fl.origins[j])) / 2) ** 2
                for j in range(loads.size - 1)]
        Hm = np.array([alpha(F, F_EVAL) for F in mids])
        for n_pairs, n_real in ((10, 4), (12, 4), (14, 6), (16, 6)):
            real, cplx = common_poles(H, n_pairs, n_real)
            X = np.array([residues(real, cplx, Hk) for Hk in H])
            Pe = _basis(2j * np.pi * F_EVAL, real, cplx)
            grid_err = np.max(np.abs((X @ Pe.T) / He - 1))
            mid_err = 0.0
            for j, F in enumerate(mids):
                _, lam = fl.weights(F)
                mid_err = max(mid_err, np.max(np.abs(Pe @ ((1 - lam) * X[j] + lam * X[j + 1])
                                                     / Hm[j] - 1)))
            n_passive = sum(passivity(_model(real, cplx, x)).passive for x in X)
            print(f"{pad}: {real.size + 2 * cplx.size} common poles: max error 6-700 Hz "
                  f"{grid_err:.3%} at the {loads.size} grid loads, {mid_err:.3%} at the "
                  f"midpoints (blended residues); passive {n_passive}/{loads.size}",
                  flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["medium"])
