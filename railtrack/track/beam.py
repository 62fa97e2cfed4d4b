"""Infinite Euler–Bernoulli beam on a piecewise-homogeneous foundation, loaded at x = 0.

One solver serves the static equilibrium (``lam = -k/EI``) and the harmonic response
(``lam = (m ω² - s(ω))/EI``): in every zone ``W'''' = lam W`` (plus a constant
particular displacement in the static case). The beam is symmetric about the load;
zone 0 starts at x = 0, zones ``0 .. nz-2`` have finite lengths, the last one is
semi-infinite and keeps only the two decaying roots.

Conditioning: each finite zone uses local basis functions ``exp(r (ξ - L))`` for roots
with positive real part and ``exp(r ξ)`` otherwise, so every basis function is at most
1 in magnitude inside its zone; derivative rows are scaled by ``kappa^-n`` with
``kappa`` the largest wavenumber ``|lam|^(1/4)``. The 10×10 systems of a three-zone
beam then stay well conditioned at any frequency.
"""
import numpy as np

__all__ = ["decaying_roots", "all_roots", "SegmentedBeam", "solve_segmented"]


def all_roots(lam):
    """The four roots ``r`` of ``r^4 = lam``, shape ``lam.shape + (4,)``."""
    q = np.asarray(lam, dtype=complex) ** 0.25
    return np.stack([q, 1j * q, -q, -1j * q], axis=-1)


def decaying_roots(lam):
    """The two roots of ``r^4 = lam`` with ``Re r < 0``, shape ``lam.shape + (2,)``.

    On the imaginary axis (undamped, propagating) the outgoing wave ``exp(-i k x)``
    for ``exp(+i ω t)`` is kept: the limit of vanishing damping.
    """
    q = np.asarray(lam, dtype=complex) ** 0.25  # principal root: Re q >= 0
    second = np.where(q.imag > 0, 1j * q, -1j * q)
    return np.stack([-q, second], axis=-1)


def _local_basis(r, xi, L=None):
    """Basis ``exp(r (ξ - L))`` for roots with ``Re r > 0`` and ``exp(r ξ)`` otherwise.

    ``L`` is the zone length (``None`` for the semi-infinite zone); every factor is at
    most 1 in magnitude inside the zone. Arguments broadcast.
    """
    if L is None:
        return np.exp(r * xi)
    return np.exp(r * (xi - np.where(r.real > 0, L, 0.0)))


class SegmentedBeam:
    """Solution of a segmented beam; evaluate with :meth:`displacement`.

    Attributes
    ----------
    roots : list of ndarray
        Per zone, shape ``batch + (4,)`` (last zone ``(2,)``), 1/m.
    coef : list of ndarray
        Per zone, coefficients of the local basis functions, m.
    lengths : ndarray, shape ``batch + (nz - 1,)``
        Lengths of the finite zones, m.
    offsets : ndarray, shape ``batch + (nz,)``
        Particular (constant) displacement of each zone, m.
    """

    def __init__(self, roots, coef, lengths, offsets):
        self.roots, self.coef, self.lengths, self.offsets = roots, coef, lengths, offsets

    def _basis(self, j, xi):
        """Local basis of zone j at local coordinate(s) ``xi``: shape ``batch + xi.shape + (nr,)``."""
        L = self.lengths[..., j][..., None, None] if j < len(self.coef) - 1 else None
        return _local_basis(self.roots[j][..., None, :], np.asarray(xi, dtype=float)[..., None], L)

    def displacement(self, x, derivative=0):
        """Displacement (or its ``derivative``-th x-derivative) at ``x`` (m), shape ``batch + x.shape``.

        ``x`` is a 1-D array of distances from the load (``|x|`` is used: symmetric beam).
        """
        x = np.abs(np.atleast_1d(np.asarray(x, dtype=float)))
        nz = len(self.coef)
        starts = np.concatenate([np.zeros(self.lengths.shape[:-1] + (1,)),
                                 np.cumsum(self.lengths, axis=-1)], axis=-1)
        out = np.zeros(self.offsets.shape[:-1] + x.shape, dtype=complex)
        for j in range(nz):
            x0 = starts[..., j][..., None]
            inside = x >= x0
            if j < nz - 1:
                inside &= x < starts[..., j + 1][..., None]
            phi = self._basis(j, x - x0) * self.roots[j][..., None, :] ** derivative
            val = np.einsum("...xk,...k->...x", phi, self.coef[j])
            if derivative == 0:
                val = val + self.offsets[..., j][..., None]
            out = np.where(inside, val, out)
        return out

    def boundary_values(self):
        """Displacement at the outer end of each finite zone, shape ``batch + (nz - 1,)``."""
        out = []
        for j in range(len(self.coef) - 1):
            phi = self._basis(j, self.lengths[..., j][..., None])[..., 0, :]
            out.append(np.einsum("...k,...k->...", phi, self.coef[j]) + self.offsets[..., j])
        return np.stack(out, axis=-1) if out else np.zeros(self.offsets.shape[:-1] + (0,))

    @property
    def w0(self):
        """Displacement under the load, shape ``batch``."""
        b = self._basis(0, np.zeros(1))[..., 0, :]
        return np.einsum("...k,...k->...", b, self.coef[0]) + self.offsets[..., 0]


def solve_segmented(lam, lengths, EI, force, offsets=None):
    """Solve the symmetric segmented beam under a point load at x = 0.

    Parameters
    ----------
    lam : array_like, shape ``batch + (nz,)``
        ``W'''' = lam W`` in each zone, 1/m⁴ (complex).
    lengths : array_like, shape ``batch + (nz - 1,)`` (broadcast)
        Lengths of the finite zones from the load outward, m (>= 0).
    EI : float
        Bending stiffness, N m².
    force : float or array_like (batch)
        Point load at x = 0 (whole beam), N, positive downward.
    offsets : array_like, shape ``batch + (nz,)``, optional
        Constant particular displacement of each zone, m (static case).

    Returns
    -------
    SegmentedBeam
        Conditions: ``W'(0) = 0``, ``EI W'''(0+) = force/2``, continuity of ``W`` … ``W'''``
        at every zone boundary, decay in the last zone.
    """
    lam = np.asarray(lam, dtype=complex)
    nz = lam.shape[-1]
    batch = lam.shape[:-1]
    lengths = np.broadcast_to(np.asarray(lengths, dtype=float), batch + (nz - 1,))
    offsets = np.zeros(batch + (nz,)) if offsets is None else np.broadcast_to(
        np.asarray(offsets, dtype=float), batch + (nz,))
    roots = [all_roots(lam[..., j]) for j in range(nz - 1)] + [decaying_roots(lam[..., -1])]
    kappa = np.max(np.abs(lam), axis=-1) ** 0.25  # batch
    rho = [r / kappa[..., None] for r in roots]
    n = 4 * (nz - 1) + 2
    M = np.zeros(batch + (n, n), dtype=complex)
    rhs = np.zeros(batch + (n,), dtype=complex)
    # scaled derivative orders 0..3 of each basis function: batch + (4, nr); products,
    # not complex powers, which numpy evaluates through exp/log
    powers = []
    for rj in rho:
        r2 = rj * rj
        powers.append(np.stack([np.ones_like(rj), rj, r2, r2 * rj], axis=-2))

    def rows(j, at_end):
        """Scaled derivatives 0..3 of zone j's basis at its start or end: ``batch + (4, nr)``."""
        if j == nz - 1:
            return powers[j]  # decaying basis exp(r ξ) is 1 at the zone start
        L = lengths[..., j][..., None]
        phi = _local_basis(roots[j], L if at_end else 0.0, L)
        return powers[j] * phi[..., None, :]

    cols = np.concatenate([[0], np.cumsum([4] * (nz - 1) + [2])])
    d0 = rows(0, at_end=False)
    M[..., 0, cols[0]:cols[1]] = d0[..., 1, :]
    M[..., 1, cols[0]:cols[1]] = d0[..., 3, :]
    rhs[..., 1] = np.asarray(force) / (2 * EI * kappa ** 3)
    for j in range(nz - 1):
        r0 = 2 + 4 * j
        M[..., r0:r0 + 4, cols[j]:cols[j + 1]] = rows(j, at_end=True)
        M[..., r0:r0 + 4, cols[j + 1]:cols[j + 2]] = -rows(j + 1, at_end=False)
        rhs[..., r0] = offsets[..., j + 1] - offsets[..., j]
    c = np.linalg.solve(M, rhs[..., None])[..., 0]
    coef = [c[..., cols[j]:cols[j + 1]] for j in range(nz)]
    return SegmentedBeam(roots, coef, lengths, offsets)
