"""Rational state-space model of a receptance matrix: common-pole fit and matrix passivity.

``α(s) ≈ C (sI − A)⁻¹ B`` (m/N), N force inputs and N displacement outputs, fitted by
vector fitting with one set of stable poles for every entry (the MIMO companion of
:func:`railtrack.statespace.siso.vector_fit`, whose partial-fraction basis it reuses).

Passivity as a matrix: the mobility ``Y(s) = s α(s)`` must be positive real,
``Y(iω) + Y(iω)^H ⪰ 0`` for every ω. Checked exactly: the frequencies where an
eigenvalue of that Hermitian matrix crosses zero are the imaginary-axis zeros of
``Φ(s) = Y(s) + Y(−s)ᵀ``, the generalised eigenvalues of its system pencil (they cannot
fall between samples); between them the smallest eigenvalue keeps its sign, so one
evaluation per interval decides it, and ``D_Φ = 2 sym(C B)`` decides ω → ∞.
"""
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.linalg import eigvals

from ..errors import ConvergenceError, require
from .siso import StateSpace, _basis, _model, _ri, _split, _stable

__all__ = ["MatrixStateSpace", "vector_fit_common", "vector_fit_matrix", "MatrixPassivity",
           "hermitian_part_min", "matrix_passivity", "enforce_matrix_passivity", "MatrixFit",
           "fit_receptance_matrix"]


@dataclass(frozen=True)
class MatrixStateSpace(StateSpace):
    """``C (sI - A)^-1 B + D``: ``A`` (n, n), ``B`` (n, N), ``C`` (N, n), ``D`` (N, N).

    Input forces N, outputs displacements m. ``order``, ``poles`` and ``freqresp``
    (shape ``f.shape + (N, N)``) as for the SISO :class:`~railtrack.statespace.siso.StateSpace`.
    """

    D: np.ndarray = None

    def __post_init__(self):
        if self.D is None:
            object.__setattr__(self, "D", np.zeros((self.C.shape[0], self.B.shape[1])))

    def __call__(self, s):
        """Transfer matrix at complex frequencies ``s`` (rad/s): shape ``s.shape + (N, N)``."""
        s = np.asarray(s, dtype=complex)
        lam, Cm, Bm = self._modal
        return np.einsum("ik,...k,kj->...ij", Cm, 1.0 / (s[..., None] - lam), Bm) + self.D

    @cached_property
    def _modal(self):
        """Eigenvalues of ``A`` and ``C``, ``B`` in its eigenvectors' coordinates (made once:
        the step choice evaluates the model at a few frequencies per candidate step)."""
        lam, V = np.linalg.eig(self.A)
        return lam, self.C @ V, np.linalg.solve(V, self.B)

    @property
    def static_gain(self):
        """``α(0)``, m/N, shape (N, N)."""
        return self.D - self.C @ np.linalg.solve(self.A, self.B)

    def to_dict(self):
        return {"A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist()}

    @classmethod
    def from_dict(cls, d):
        return cls(*(np.asarray(d[k], dtype=float) for k in ("A", "B", "C", "D")))


def _realise(real, cplx, coef, N):
    """MIMO realisation with the SISO basis blocks of :func:`_model`, one per input.

    ``coef`` (nb, N, N): the residue matrix of each real basis function.
    """
    nr, nc = real.size, cplx.size
    siso = _model(real, cplx, np.zeros(coef.shape[0]))
    # SISO state i carries basis column: real ones in order, then (c', c'') of each pair
    column = list(range(nr)) + [nr + k + j * nc for k in range(nc) for j in (0, 1)]
    eye = np.eye(N)
    A = np.kron(siso.A, eye)
    B = np.kron(siso.B[:, None], eye)
    C = np.concatenate([coef[c] for c in column], axis=1)  # state (i, n) -> i N + n
    return MatrixStateSpace(A, B, C)


def vector_fit_common(s, H, n_pairs, weights=None, n_iter=30, n_real=0, fast=False):
    """Fit ``H_e(s) ≈ Σ_k r_ek/(s - p_k)``, ``e = 1..m``, with one set of stable poles.

    The common-pole (relaxed) vector-fitting iteration behind :func:`vector_fit_matrix`
    and the fits across the sleeper bay (:mod:`railtrack.statespace.bayfits`).

    Parameters
    ----------
    s : ndarray, shape (n,)
        Complex frequencies ``i ω`` (rad/s).
    H : ndarray, shape (n, m)
        Samples of the ``m`` responses.
    n_pairs, n_real : int
        Number of complex pole pairs and real poles.
    weights : ndarray, shape (n,) or (n, m), optional
        Least-squares weights per frequency (and per response), for ``H`` (default:
        1 / the largest response at each frequency).
    fast : bool
        Solve the pole relocation per response by QR and keep only the rows that bear on
        the common σ (Deschrijver et al., IEEE MWCL 18(6) 2008): the same least-squares
        solution, at a cost linear in ``m`` instead of cubic.

    Returns
    -------
    real, cplx : ndarray
        Real poles and the upper-half members of the complex pairs (rad/s).
    coef : ndarray, shape (n_real + 2 n_pairs, m)
        Coefficients of each response on the real partial-fraction basis of
        :func:`railtrack.statespace.siso._basis` (the ``coef`` of ``_model``).
    """
    H = np.asarray(H, dtype=complex)
    n, ne = H.shape
    h0 = np.max(np.abs(H))
    He = H / h0
    w = (1.0 / np.max(np.abs(He), axis=1)) if weights is None else \
        np.asarray(weights, dtype=float).reshape(n, -1) * h0
    w = np.broadcast_to(w.reshape(n, -1), (n, ne))
    om = np.abs(s.imag)
    om = om[om > 0]
    lo, hi = np.quantile(om, 0.02), om.max()
    beta = np.geomspace(lo, hi, n_pairs)
    poles = np.concatenate([-beta / 100 + 1j * beta, -beta / 100 - 1j * beta,
                            -np.geomspace(lo, hi, n_real)])
    for _ in range(n_iter):
        real, cplx = _split(poles)
        basis = _basis(s, real, cplx)
        nb = basis.shape[1]
        if fast:
            sig = _model(real, cplx, _sigma_fast(basis, He, w))
        else:
            # unknowns: residues of σ H_e per entry, then the residues of σ (constant 1)
            M = np.zeros((ne * n, ne * nb + nb), dtype=complex)
            for e in range(ne):
                Phi = basis * w[:, e, None]
                M[e * n:(e + 1) * n, e * nb:(e + 1) * nb] = Phi
                M[e * n:(e + 1) * n, ne * nb:] = -He[:, e, None] * Phi
            rhs = (He * w).T.reshape(-1)
            x, *_ = np.linalg.lstsq(_ri(M), np.concatenate([rhs.real, rhs.imag]), rcond=None)
            sig = _model(real, cplx, x[ne * nb:])
        new = _stable(np.linalg.eigvals(sig.A - np.outer(sig.B, sig.C)))  # zeros of σ
        done = np.allclose(np.sort_complex(new), np.sort_complex(poles), rtol=1e-10)
        poles = new
        if done:
            break
    real, cplx = _split(poles)
    basis = _basis(s, real, cplx)
    coef = np.empty((basis.shape[1], ne))
    same = np.all(w == w[:, :1])
    for e in range(1 if same else ne):  # one least-squares solve when the weights agree
        Phi = basis * w[:, e, None]
        rhs = He * w[:, e, None] if same else He[:, e:e + 1] * w[:, e, None]
        x, *_ = np.linalg.lstsq(_ri(Phi), np.vstack([rhs.real, rhs.imag]), rcond=None)
        if same:
            coef[:] = x
        else:
            coef[:, e] = x[:, 0]
    return real, cplx, coef * h0


def _sigma_fast(basis, He, w):
    """σ's coefficients of the relaxed step: per response the QR of ``[Φ w, −H w Φ]``
    eliminates its own residues; the trailing rows of all responses are solved together."""
    nb = basis.shape[1]
    rows, rhs = [], []
    for e in range(He.shape[1]):
        Phi = basis * w[:, e, None]
        # R of [M | b] holds Qᵀ b in its last column: Q itself is never formed
        R = np.linalg.qr(_ri(np.hstack([Phi, -He[:, e, None] * Phi,
                                        (He[:, e] * w[:, e])[:, None]])), mode="r")
        rows.append(R[nb:2 * nb, nb:2 * nb])
        rhs.append(R[nb:2 * nb, 2 * nb])
    x, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
    return x


def vector_fit_matrix(s, H, n_pairs, weights=None, n_iter=30, n_real=0, symmetric=True,
                      fast=False):
    """Fit ``H(s) ≈ Σ R_k/(s - p_k)`` with poles common to every entry (stable, real system).

    Parameters
    ----------
    s : ndarray, shape (n,)
        Complex frequencies ``i ω`` (rad/s).
    H : ndarray, shape (n, N, N)
        Samples to fit.
    n_pairs, n_real : int
        Number of complex pole pairs and real poles.
    weights : ndarray, shape (n,), optional
        Least-squares weights per frequency (default: 1 / the largest entry, so that the
        error is relative to the largest entry at each frequency).
    symmetric : bool
        Fit the upper triangle and mirror it (reciprocal systems); the residue matrices
        are then symmetric.
    fast : bool
        The pole relocation per entry by QR (:func:`vector_fit_common`'s ``fast``): the
        same least-squares solution at a cost linear in the number of entries.
    """
    H = np.asarray(H, dtype=complex)
    n, N, _ = H.shape
    rows, cols = np.triu_indices(N) if symmetric else np.indices((N, N)).reshape(2, -1)
    He = H[:, rows, cols]  # (n, ne)
    real, cplx, x = vector_fit_common(s, He, n_pairs, weights, n_iter, n_real, fast=fast)
    coef = np.zeros((x.shape[0], N, N))
    coef[:, rows, cols] = x
    if symmetric:
        coef[:, cols, rows] = x
    return _realise(real, cplx, coef, N)


@dataclass(frozen=True)
class MatrixPassivity:
    """Result of the passivity check of the mobility matrix ``Y(s) = s α(s)``."""

    passive: bool
    crossings: np.ndarray
    """Angular frequencies (rad/s) where an eigenvalue of ``Y + Y^H`` crosses zero."""
    violations: list = field(default_factory=list)
    """``(ω_lo, ω_hi)`` bands where ``Y + Y^H`` has a negative eigenvalue (``inf`` allowed)."""
    margin: float = 0.0
    """``min λ_min(Y + Y^H) / (2 ‖Y‖₂)`` over the margin band."""


def hermitian_part_min(ss, omega):
    """Smallest eigenvalue of ``Y(iω) + Y(iω)^H`` (``Y = s α``) at ``omega`` (rad/s)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    Y = 1j * omega[:, None, None] * ss(1j * omega)
    return np.linalg.eigvalsh(Y + np.conj(np.swapaxes(Y, 1, 2)))[:, 0]


def matrix_passivity(ss, f_max=1e5, margin_band=(1.0, 5000.0)):
    """Exact passivity check of ``Y(s) = s α(s)`` for a strictly proper ``ss``."""
    require(not np.any(ss.D), "matrix passivity: only strictly proper receptance models")
    A, B = ss.A, ss.B
    Cy, Dy = ss.C @ A, ss.C @ B  # Y(s) = C A (sI - A)^-1 B + C B
    n, N = A.shape[0], B.shape[1]
    # Φ(s) = Y(s) + Y(-s)ᵀ: A_Φ = diag(A, -Aᵀ), B_Φ = [B; -Cyᵀ], C_Φ = [Cy, Bᵀ]
    Ap = np.block([[A, np.zeros((n, n))], [np.zeros((n, n)), -A.T]])
    Bp = np.vstack([B, -Cy.T])
    Cp = np.hstack([Cy, B.T])
    pencil_a = np.block([[Ap, Bp], [Cp, Dy + Dy.T]])
    pencil_b = np.zeros_like(pencil_a)
    pencil_b[:2 * n, :2 * n] = np.eye(2 * n)
    z = eigvals(pencil_a, pencil_b)
    z = z[np.isfinite(z)]
    scale = np.max(np.abs(ss.poles))
    on_axis = z[(np.abs(z.real) <= 1e-7 * np.maximum(np.abs(z), scale * 1e-3))
                & (z.imag > 1e-9 * scale)]
    crossings = np.unique(np.round(np.sort(on_axis.imag), 9))
    edges = np.concatenate([[0.0], crossings, [np.inf]])
    mids = np.array([(lo + hi) / 2 if np.isfinite(hi) else max(2 * lo, 2 * np.pi * f_max)
                     for lo, hi in zip(edges[:-1], edges[1:])])
    neg = hermitian_part_min(ss, mids) < 0
    violations = [(lo, hi) for lo, hi, bad in zip(edges[:-1], edges[1:], neg) if bad]
    grid = 2 * np.pi * np.geomspace(*margin_band, 2000)
    Y = 1j * grid[:, None, None] * ss(1j * grid)
    norm = np.linalg.norm(Y, 2, axis=(1, 2))
    margin = float(np.min(hermitian_part_min(ss, grid) / (2 * norm)))
    # Y(i∞) + Y(i∞)^H = 2 sym(C B): zero for a receptance falling faster than 1/s, so
    # only a negative part beyond rounding (1e-12 of the largest |Y|) is a violation
    if np.linalg.eigvalsh(Dy + Dy.T)[0] < -1e-12 * norm.max() and \
            not any(np.isinf(v[1]) for v in violations):
        violations.append((edges[-2], np.inf))
    return MatrixPassivity(not violations, crossings, violations, margin)


@dataclass(frozen=True)
class MatrixFit:
    """A fitted receptance-matrix model with its accuracy and passivity record."""

    model: MatrixStateSpace
    band: tuple
    """Fitted band, Hz."""
    n_pairs: int
    """Complex pole pairs common to all entries (order = 2 N n_pairs)."""
    max_rel_error_6_700: float
    """Largest entry error over 6–700 Hz, relative to the largest entry at that frequency."""
    max_rel_error_band: float
    """The same over the whole band."""
    static_rel_error: float
    """Static matrix error relative to its largest entry."""
    passivity: MatrixPassivity
    enforced: bool = False
    """True when passivity enforcement changed the fit."""


def fit_receptance_matrix(receptance_fn, band=(1.0, 5000.0), target_core=0.005,
                          target_band=0.02, max_pairs=40, core_weight=4.0, n_samples=500,
                          fast=False, progress=None, passive_tries=0, enforced_core=None):
    """Fit ``receptance_fn(f) -> α`` (m/N, shape (n, N, N)) with the fewest common poles
    meeting the targets (errors relative to the largest entry per frequency, measured on
    a grid twice as dense as the fitting grid; static matrix within 0.5 %), as
    :func:`railtrack.statespace.siso.fit_receptance` does for one wheel. Stable by
    construction; passivity is checked exactly and, where it fails, enforced
    (:func:`enforce_matrix_passivity`, on the fitting samples and weights).

    ``fast``: :func:`vector_fit_matrix`'s; ``progress(n_pairs)`` is called before each
    number of pole pairs is tried (3 … ``max_pairs``).
    ``passive_tries``: when the first fit meeting the targets is not passive, enforce it
    and accept it if it still meets them (``enforced_core`` for the 6–700 Hz error, default
    ``target_core``), else try up to that many higher orders the same way, before the
    first one is enforced whatever it costs (under a light bogie the violations lie above
    5 kHz, outside the band, and enforcing the order-22 fit took 0.2 % to 0.9 %).
    """
    f_fit = np.geomspace(band[0], band[1], n_samples)
    f_eval = np.geomspace(band[0], band[1], 2 * n_samples + 1)
    a_eval = receptance_fn(f_eval)
    f_all = np.concatenate([[1e-3], f_fit])
    a_all = receptance_fn(f_all)  # the static point pins the low-frequency end
    w = 1 / np.abs(a_all).max(axis=(1, 2)) * np.where((f_all >= 6) & (f_all <= 700),
                                                       core_weight, 1.0)
    w[0] *= 10
    core = (f_eval >= 6) & (f_eval <= 700)
    scale = np.abs(a_eval).max(axis=(1, 2))
    best = first = None
    tries = 0
    for n_pairs in range(3, max_pairs + 1):
        if progress is not None:
            progress(n_pairs)
        model = vector_fit_matrix(2j * np.pi * f_all, a_all, n_pairs, w, fast=fast)
        if np.any(model.poles.real >= 0):
            continue
        rel = np.abs(model.freqresp(f_eval) - a_eval).max(axis=(1, 2)) / scale
        static = np.abs(model.freqresp([1e-3])[0] - a_all[0]).max() / np.abs(a_all[0]).max()
        errs = (float(rel[core].max()), float(rel.max()), float(static))
        if best is None or errs[0] < best[2][0]:
            best = (model, n_pairs, errs)
        if errs[0] <= target_core and errs[1] <= target_band and errs[2] <= 0.005:
            first = first or (model, n_pairs, errs)
            if not passive_tries:
                break
            chk = matrix_passivity(model)
            if chk.passive:  # meets the targets and is passive as fitted
                return MatrixFit(model, tuple(band), n_pairs, *errs, chk)
            try:  # enforced: accepted when it still meets the targets (core: enforced_core)
                fixed = enforce_matrix_passivity(model, 2j * np.pi * f_all, w)
            except ConvergenceError:
                fixed = None
            if fixed is not None:
                rel = np.abs(fixed.freqresp(f_eval) - a_eval).max(axis=(1, 2)) / scale
                static = (np.abs(fixed.freqresp([1e-3])[0] - a_all[0]).max()
                          / np.abs(a_all[0]).max())
                fe = (float(rel[core].max()), float(rel.max()), float(static))
                if (fe[0] <= (enforced_core or target_core) and fe[1] <= target_band
                        and fe[2] <= 0.005):
                    return MatrixFit(fixed, tuple(band), n_pairs, *fe, matrix_passivity(fixed),
                                     enforced=True)
            tries += 1
            if tries > passive_tries:
                break
    require(best is not None, f"receptance matrix fit: no stable fit up to {max_pairs} pairs")
    model, n_pairs, errs = first or best
    chk = matrix_passivity(model)
    if chk.passive:
        return MatrixFit(model, tuple(band), n_pairs, *errs, chk)
    model = enforce_matrix_passivity(model, 2j * np.pi * f_all, w)
    rel = np.abs(model.freqresp(f_eval) - a_eval).max(axis=(1, 2)) / scale
    static = np.abs(model.freqresp([1e-3])[0] - a_all[0]).max() / np.abs(a_all[0]).max()
    return MatrixFit(model, tuple(band), n_pairs, float(rel[core].max()), float(rel.max()),
                     float(static), matrix_passivity(model), enforced=True)


def enforce_matrix_passivity(ss, s, weights, max_iter=30, f_max=1e5):
    """Perturb ``C`` of ``ss`` until the mobility matrix is positive real.

    Each iteration adds, inside every violation band, constraints
    ``v^H (Y + Y^H) v >= ε`` at the band's five worst frequencies (``v`` the eigenvector
    of the smallest eigenvalue there; linear in ``C``), keeps ``v^H sym(C B) v >= 0`` on
    the eigenvectors of ``sym(C B)`` (ω → ∞), and solves the quadratic programme that
    changes the response on ``(s, weights)`` the least (SLSQP on scaled variables). A
    reciprocal model stays reciprocal (the programme is symmetric under transposition).
    Raises :class:`ConvergenceError` if the model stays non-passive.
    """
    from scipy.optimize import minimize

    A, B, C0 = ss.A, ss.B, ss.C
    n, N = A.shape[0], B.shape[1]
    eye = np.eye(n)

    def X(sv):
        """``(sI - A)^-1 B`` per frequency: (len(sv), n, N); ``α = C X``."""
        return np.linalg.solve(np.asarray(sv)[:, None, None] * eye - A,
                               np.broadcast_to(B, (len(sv), n, N)))

    Xs = X(np.asarray(s)) * np.asarray(weights)[:, None, None]
    # objective Σ |ΔC X w|² = Σ_j ΔC_j Q ΔC_jᵀ with Q = Σ Re(X X^H)
    Q = np.einsum("sik,sjk->ij", Xs, Xs.conj()).real
    col = np.sqrt(np.maximum(np.diag(Q), np.max(np.diag(Q)) * 1e-30))
    Qs = Q / np.outer(col, col)
    scale = np.tile(col, N)
    y_scale = np.max(np.abs(np.asarray(s)[:, None, None] * np.einsum("ik,skj->sij", C0, X(s))))
    D0 = C0 @ B
    rows = [2 * np.real(np.outer(v.conj(), B @ v)).ravel() for v in np.linalg.eigh(D0 + D0.T)[1].T]
    rhs = [0.0] * N
    C = C0.copy()
    for _ in range(max_iter):
        cur = MatrixStateSpace(A, B, C)
        chk = matrix_passivity(cur, f_max)
        if chk.passive:
            return cur
        for lo, hi in chk.violations:
            hi = hi if np.isfinite(hi) else max(10 * lo, 2 * np.pi * f_max)
            grid = np.geomspace(max(lo, 1e-3), hi, 400)
            for w in grid[np.argsort(hermitian_part_min(cur, grid))[:5]]:
                Xw = X([1j * w])[0]
                Y = 1j * w * C @ Xw
                v = np.linalg.eigh(Y + Y.conj().T)[1][:, 0]
                rows.append(2 * np.real(1j * w * np.outer(v.conj(), Xw @ v)).ravel())
                rhs.append(1e-6 * y_scale)
        R = np.array(rows) / y_scale  # constraint rows on ΔC (N·n, row-major)
        t = np.array(rhs) / y_scale
        base = R @ C0.ravel()
        Rs = R / scale
        res = minimize(lambda y: float(np.einsum("ji,ik,jk->", y.reshape(N, n), Qs,
                                                 y.reshape(N, n))),
                       np.zeros(N * n), jac=lambda y: (2 * y.reshape(N, n) @ Qs).ravel(),
                       method="SLSQP",
                       constraints=[{"type": "ineq", "fun": lambda y: Rs @ y + base - t,
                                     "jac": lambda y: Rs}],
                       options={"maxiter": 500, "ftol": 1e-16})
        C = C0 + (res.x / scale).reshape(N, n)
    raise ConvergenceError("matrix passivity enforcement did not converge; try a higher order")
