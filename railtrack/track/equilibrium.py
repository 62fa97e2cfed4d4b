"""Static equilibrium of the rail on the nonhomogeneous two-layer foundation.

``EI w'''' + q(w) = Q δ(x)`` with ``q`` the trilinear law of :mod:`railtrack.track.equivalent`
(docs/model.md section 3). Each zone is affine, ``q = k_j w + c_j``, so a zone's solution is a
beam-on-elastic-foundation solution plus the constant ``-c_j/k_j``. Given the zone
lengths the remaining conditions are linear (:func:`railtrack.track.beam.solve_segmented`);
the lengths ``l1``, ``l2`` follow from ``w(l1) = w23`` and ``w(l1 + l2) = w12`` by
Newton–Raphson on the reduced system (the 10 constants eliminated exactly at each
iterate). Light loads remove zones: with ``w(0) < w23`` there is no inner zone, with
``w(0) < w12`` the foundation is linear.
"""
from dataclasses import dataclass

import numpy as np

from .beam import solve_segmented
from ..errors import ConvergenceError, ParameterError, positive

__all__ = ["Equilibrium", "solve_equilibrium", "equilibrium_of", "newton_fd"]


@dataclass(frozen=True)
class Equilibrium:
    """Static state of the rail under a wheel load."""

    load: float
    """Wheel load Q, N."""
    w0: float
    """Rail displacement under the load, m."""
    l1: float
    """Length of the inner (stiff) zone, m; 0 when the load is too light for it."""
    l2: float
    """Length of the middle (moderate) zone, m; 0 when absent."""
    zones: tuple
    """``(k_pad, k_ballast)`` tangent layer stiffnesses (N/m²) of inner, middle, outer."""
    n_active: int
    """Number of zones actually present (1 to 3), counted from the outer zone inward."""
    law: object
    """The :class:`~railtrack.track.equivalent.TrilinearLaw` used."""
    EI: float
    """Rail bending stiffness, N m²."""
    iterations: int
    """Newton iterations taken."""

    def active_zones(self):
        """Tangent stiffnesses and lengths of the zones present, from the load outward.

        Returns ``(zones, lengths)``: a list of ``(k_pad, k_ballast)`` and an array of
        the ``n_active - 1`` finite lengths.
        """
        zones = list(self.zones[3 - self.n_active:])
        lengths = np.array([self.l1, self.l2][3 - self.n_active:])
        return zones, lengths

    def displacement(self, x):
        """Static rail displacement ``w(x)`` (m) at distances ``x`` (m) from the load."""
        return _solve(self.law, self.EI, self.load, self.n_active,
                      np.array([self.l1, self.l2][3 - self.n_active:])).displacement(x)[0].real


def _solve(law, EI, Q, n_active, lengths):
    affine = law.zone_affine()[3 - n_active:]
    k = np.array([a[0] for a in affine])
    c = np.array([a[1] for a in affine])
    lengths = np.atleast_2d(lengths)
    batch = lengths.shape[0]
    lam = np.broadcast_to(-k / EI, (batch, n_active))
    return solve_segmented(lam, lengths, EI, Q, offsets=np.broadcast_to(-c / k, (batch, n_active)))


def _residual(law, EI, Q, n_active, lengths):
    """``w`` at the zone boundaries minus the transition displacements, shape (batch, n-1)."""
    targets = np.array([law.w23, law.w12])[3 - n_active:]
    return _solve(law, EI, Q, n_active, lengths).boundary_values().real - targets


def _newton(law, EI, Q, n_active, beta, tol, max_iter):
    nl = n_active - 1
    # start from the best point of a coarse scan: the residual is smooth but the
    # Newton basin shrinks when a zone is short
    grid = np.linspace(0.02, 4.0, 40) / beta
    starts = np.stack(np.meshgrid(*([grid] * nl), indexing="ij"), -1).reshape(-1, nl)
    res = _residual(law, EI, Q, n_active, starts)
    x = starts[np.argmin(np.abs(res).sum(-1))]
    scale = max(law.w23, 1e-12)
    found = newton_fd(lambda X: _residual(law, EI, Q, n_active, X), x, 1e-7 / beta,
                      tol * scale, max_iter, admissible=lambda xn: np.all(xn >= 0),
                      project=lambda xn: np.maximum(xn, 0.0))
    if found is not None:
        return found
    raise ConvergenceError(
        f"static equilibrium: Newton–Raphson for the zone lengths did not converge in "
        f"{max_iter} iterations (load {Q:.6g} N); try a smaller load or check the "
        "characteristics")


def newton_fd(residual, x, h, tol, max_iter, admissible=lambda x: True, project=lambda x: x):
    """Newton–Raphson with a forward-difference Jacobian and backtracking.

    ``residual`` maps a batch of points, shape (k, n), to residuals (k, n), so the
    Jacobian's probes are one call. A step is halved until the point is ``admissible``
    and the largest residual falls; ``project`` maps the accepted point back into the
    domain. Returns ``(x, iterations)`` once ``max|residual| < tol``, or ``None``.
    """
    n = x.size
    for it in range(1, max_iter + 1):
        r = residual(np.vstack([x, x + h * np.eye(n)]))
        f = r[0]
        if np.max(np.abs(f)) < tol:
            return x, it
        J = (r[1:] - f).T / h
        try:
            dx = np.linalg.solve(J, -f)
        except np.linalg.LinAlgError:
            return None
        t = 1.0
        while t > 1e-4:  # backtracking keeps the point admissible and the residual falling
            xn = x + t * dx
            if admissible(xn) and np.max(np.abs(residual(xn[None])[0])) < np.max(np.abs(f)):
                break
            t /= 2
        x = project(x + t * dx)
    return None


def solve_equilibrium(law, EI, Q, w_limit=np.inf, tol=1e-10, max_iter=60):
    """Static equilibrium under the wheel load ``Q``.

    Parameters
    ----------
    law : TrilinearLaw
        Equivalent track characteristic.
    EI : float
        Rail bending stiffness, N m².
    Q : float
        Wheel load, N (> 0).
    w_limit : float
        Applicability limit of the bilinear approximation, m. A load whose rail
        displacement exceeds it raises :class:`ParameterError`.
    tol : float
        Newton tolerance on the transition displacements, relative to ``w23``.

    Returns
    -------
    Equilibrium
    """
    Q = positive("load", Q, "N")
    EI = positive("EI", EI, "N m^2")
    k1 = law.slopes[0]
    beta = (k1 / (4 * EI)) ** 0.25
    zones = tuple(law.zone_layers())
    lengths, iterations = np.zeros(0), 0
    n_active = 1
    if Q / (8 * EI * beta ** 3) > law.w12:
        n_active = 2
        lengths, iterations = _newton(law, EI, Q, 2, beta, tol, max_iter)
        if _solve(law, EI, Q, 2, lengths).w0[0].real > law.w23:
            n_active = 3
            lengths, iterations = _newton(law, EI, Q, 3, beta, tol, max_iter)
    w0 = float(_solve(law, EI, Q, n_active, lengths).w0[0].real)
    if w0 > w_limit:
        raise ParameterError(
            f"load {Q:.6g} N gives a rail displacement of {w0 * 1e3:.4g} mm, beyond the "
            f"applicability limit of the bilinear approximation ({w_limit * 1e3:.4g} mm); "
            "allowed: loads whose rail displacement stays below the limit")
    full = np.concatenate([np.zeros(3 - n_active), lengths])
    return Equilibrium(Q, w0, float(full[0]), float(full[1]), zones, n_active, law, EI,
                       iterations)


def equilibrium_of(params, pad, load=None):
    """Equilibrium of a parameter set's pad variant (docs/model.md section 3).

    Parameters
    ----------
    params, pad
        Parameter set and pad variant, as for :func:`railtrack.frequency.receptance.rail_receptance`.
    load : float, optional
        Static wheel load, N (default: the parameter set's).

    Returns
    -------
    Equilibrium
        ``w0`` (m), zone lengths ``l1``, ``l2`` (m) and the zones' layer stiffnesses.
        Raises :class:`ParameterError` beyond the applicability limit.
    """
    variant = params.variant(pad)
    return solve_equilibrium(variant.law, params.EI, params.load if load is None else load,
                             w_limit=variant.w_limit)
