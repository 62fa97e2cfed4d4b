"""Infinite Euler–Bernoulli beam on a piecewise-homogeneous foundation under point loads.

The general (unsymmetric) companion of :func:`railtrack.track.beam.solve_segmented`: nodes
``x_0 < … < x_{M-1}`` split the line into ``M + 1`` segments (two semi-infinite), in each
``W'''' = lam W`` plus a constant particular displacement (static case). A node is a
zone boundary, a load point, or both; at every node ``W, W', W''`` are continuous and
``EI [W''']`` jumps by the point load there (``EI W'''' = P δ(x - x_i)``, downward).
Several load cases (columns of ``forces``) share one factorisation, so the receptance
matrix of N wheels is one batched solve per frequency.

Conditioning as in :mod:`railtrack.track.beam` (whose root and basis functions this reuses):
local basis functions at most 1 in magnitude inside their segment, derivative rows
scaled by ``kappa^-n``.
"""
import numpy as np

from .beam import _local_basis, all_roots, decaying_roots

__all__ = ["LineBeam", "solve_line"]


def _segment_roots(lam, nseg):
    """Roots per segment: the left one keeps the roots decaying towards -inf."""
    if nseg == 1:
        raise ValueError("solve_line needs at least one node")
    return ([-decaying_roots(lam[..., 0])] + [all_roots(lam[..., j]) for j in range(1, nseg - 1)]
            + [decaying_roots(lam[..., -1])])


class LineBeam:
    """Solution of :func:`solve_line`; evaluate with :meth:`displacement` or :meth:`node_values`.

    Attributes
    ----------
    roots : list of ndarray
        Per segment, shape ``batch + (nr,)`` (2 for the semi-infinite ones, else 4), 1/m.
    coef : list of ndarray
        Per segment, coefficients of the local basis, shape ``batch + (nr, ncases)``, m.
    nodes : ndarray, shape ``batch + (M,)``
        Node positions, m.
    offsets : ndarray, shape ``batch + (M + 1,)``
        Particular (constant) displacement per segment, m.
    """

    def __init__(self, roots, coef, nodes, offsets):
        self.roots, self.coef, self.nodes, self.offsets = roots, coef, nodes, offsets

    def _phi(self, j, xi):
        """Local basis of segment j at local coordinates ``xi``: ``batch + xi.shape + (nr,)``."""
        nseg = len(self.coef)
        L = None
        if 0 < j < nseg - 1:
            L = (self.nodes[..., j] - self.nodes[..., j - 1])[..., None, None]
        return _local_basis(self.roots[j][..., None, :], xi[..., None], L)

    def displacement(self, x, derivative=0):
        """``W`` (or its ``derivative``-th x-derivative) at ``x`` (m, 1-D).

        Returns shape ``batch + x.shape + (ncases,)``, complex.
        """
        x = np.atleast_1d(np.asarray(x, dtype=float))
        nseg = len(self.coef)
        ncases = self.coef[0].shape[-1]
        out = np.zeros(self.offsets.shape[:-1] + x.shape + (ncases,), dtype=complex)
        for j in range(nseg):
            origin = self.nodes[..., max(j - 1, 0)][..., None]  # segment 0: xi = x - x_0 <= 0
            inside = np.ones(origin.shape[:-1] + x.shape, dtype=bool)
            if j > 0:
                inside &= x >= self.nodes[..., j - 1][..., None]
            if j < nseg - 1:
                inside &= x < self.nodes[..., j][..., None]
            phi = self._phi(j, x - origin) * self.roots[j][..., None, :] ** derivative
            val = np.einsum("...xk,...kc->...xc", phi, self.coef[j])
            if derivative == 0:
                val = val + self.offsets[..., j][..., None, None]
            out = np.where(inside[..., None], val, out)
        return out

    def node_values(self):
        """Displacement at every node, shape ``batch + (M, ncases)`` (start of the segment
        to the right, where every basis function is evaluated at ``ξ = 0``)."""
        out = []
        for j in range(1, len(self.coef)):
            phi = self._phi(j, np.zeros(self.nodes.shape[:-1] + (1,)))[..., 0, :]
            out.append(np.einsum("...k,...kc->...c", phi, self.coef[j])
                       + self.offsets[..., j][..., None])
        return np.stack(out, axis=-2)


def solve_line(lam, nodes, EI, forces, offsets=None):
    """Solve the infinite segmented beam under point loads at its nodes.

    Parameters
    ----------
    lam : array_like, shape ``batch + (M + 1,)``
        ``W'''' = lam W`` per segment from left to right, 1/m⁴ (complex).
    nodes : array_like, shape ``batch + (M,)`` (broadcast), M >= 1
        Strictly increasing node positions, m.
    EI : float
        Bending stiffness, N m².
    forces : array_like, shape ``(M, ncases)`` or ``batch + (M, ncases)``
        Point load at each node per load case, N, positive downward.
    offsets : array_like, shape ``batch + (M + 1,)``, optional
        Constant particular displacement per segment, m (static case).

    Returns
    -------
    LineBeam
        Conditions: continuity of ``W, W', W''`` at every node, ``EI (W'''(x_i+) -
        W'''(x_i-)) = P_i``, decay at both ends.
    """
    lam = np.asarray(lam, dtype=complex)
    nseg = lam.shape[-1]
    batch = lam.shape[:-1]
    nodes = np.broadcast_to(np.asarray(nodes, dtype=float), batch + (nseg - 1,))
    offsets = np.zeros(batch + (nseg,)) if offsets is None else np.broadcast_to(
        np.asarray(offsets, dtype=float), batch + (nseg,))
    forces = np.asarray(forces, dtype=float)
    ncases = forces.shape[-1]
    roots = _segment_roots(lam, nseg)
    kappa = np.max(np.abs(lam), axis=-1) ** 0.25
    lengths = np.diff(nodes, axis=-1)  # finite segments 1 .. nseg-2

    def rows(j, at_end):
        """Scaled derivatives 0..3 of segment j's basis at its start or end: ``batch + (4, nr)``."""
        rho = roots[j] / kappa[..., None]
        r2 = rho * rho
        powers = np.stack([np.ones_like(rho), rho, r2, r2 * rho], axis=-2)
        if j == 0 or j == nseg - 1:
            return powers  # semi-infinite bases are 1 at their node
        L = lengths[..., j - 1][..., None]
        return powers * _local_basis(roots[j], L if at_end else 0.0, L)[..., None, :]

    n = 4 * (nseg - 1)
    cols = np.concatenate([[0], np.cumsum([2] + [4] * (nseg - 2) + [2])])
    M = np.zeros(batch + (n, n), dtype=complex)
    rhs = np.zeros(batch + (n, ncases), dtype=complex)
    for i in range(nseg - 1):  # node i between segments i and i + 1
        r0 = 4 * i
        M[..., r0:r0 + 4, cols[i]:cols[i + 1]] = rows(i, at_end=True)
        M[..., r0:r0 + 4, cols[i + 1]:cols[i + 2]] = -rows(i + 1, at_end=False)
        rhs[..., r0, :] = (offsets[..., i + 1] - offsets[..., i])[..., None]
        rhs[..., r0 + 3, :] = -forces[..., i, :] / (EI * kappa[..., None] ** 3)
    c = np.linalg.solve(M, rhs)
    coef = [c[..., cols[j]:cols[j + 1], :] for j in range(nseg)]
    return LineBeam(roots, coef, nodes, offsets)
