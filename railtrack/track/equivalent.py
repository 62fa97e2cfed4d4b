"""Equivalent (static) track characteristic: distributed load ``q`` versus rail displacement ``w``.

Pad and ballast act in series (the sleeper mass plays no static role). With both
bilinear, ``q(w)`` is trilinear (docs/model.md section 2). Loads per unit length in N/m,
stiffnesses in N/m², displacements in m.
"""
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .characteristics import Bilinear
from ..errors import positive

__all__ = ["TrilinearLaw", "series_stiffness", "series_deflection", "applicability_limit",
           "equivalent_rms_error"]


def series_stiffness(a, b):
    """Stiffness of two springs in series."""
    return a * b / (a + b)


@dataclass(frozen=True)
class TrilinearLaw:
    """Trilinear ``q(w)`` of a bilinear pad and a bilinear ballast in series."""

    pad: Bilinear
    """Pad law per support (N/m)."""
    ballast: Bilinear
    """Ballast law per support (N/m)."""
    d: float
    """Sleeper bay, m."""

    def __post_init__(self):
        positive("sleeper bay d", self.d, "m")

    # layer stiffnesses per unit length, N/m²
    @property
    def k1e(self):
        return self.pad.k_elastic / self.d

    @property
    def k1r(self):
        return self.pad.k_rigid / self.d

    @property
    def k2e(self):
        return self.ballast.k_elastic / self.d

    @property
    def k2r(self):
        return self.ballast.k_rigid / self.d

    @property
    def pad_first(self):
        """True when the pad reaches its rigid part at a lower load than the ballast."""
        return self.pad.transition_load <= self.ballast.transition_load

    @property
    def q12(self):
        """First transition load per unit length, N/m."""
        return min(self.pad.transition_load, self.ballast.transition_load) / self.d

    @property
    def q23(self):
        """Second transition load per unit length, N/m."""
        return max(self.pad.transition_load, self.ballast.transition_load) / self.d

    def deflection(self, q):
        """Rail displacement ``w`` (m) under distributed load ``q`` (N/m), q >= 0."""
        P = np.asarray(q, dtype=float) * self.d
        return series_deflection(self.pad, self.ballast, P)

    @property
    def w12(self):
        return float(self.deflection(self.q12))

    @property
    def w23(self):
        return float(self.deflection(self.q23))

    def zone_layers(self):
        """Tangent layer stiffnesses ``(k_pad, k_ballast)`` of the three zones, N/m².

        Inner (both rigid), middle (the layer that went rigid first is rigid, the
        other elastic), outer (both elastic).
        """
        middle = (self.k1r, self.k2e) if self.pad_first else (self.k1e, self.k2r)
        return [(self.k1r, self.k2r), middle, (self.k1e, self.k2e)]

    @property
    def slopes(self):
        """``(k1, k2, k3)``: slopes of the elastic, moderate and stiff portions, N/m²."""
        z = self.zone_layers()
        return tuple(series_stiffness(*z[i]) for i in (2, 1, 0))

    def load(self, w):
        """Distributed load ``q`` (N/m) at rail displacement ``w`` (m).

        Below ``w12`` the law continues with slope ``k1`` (uplift included).
        """
        w = np.asarray(w, dtype=float)
        k1, k2, k3 = self.slopes
        w12, w23, q12, q23 = self.w12, self.w23, self.q12, self.q23
        return np.where(w < w12, k1 * w,
                        np.where(w < w23, q12 + k2 * (w - w12), q23 + k3 * (w - w23)))

    def zone_affine(self):
        """``[(k_j, c_j)]`` with ``q = k_j w + c_j`` in the inner, middle, outer zones."""
        k1, k2, k3 = self.slopes
        return [(k3, self.q23 - k3 * self.w23), (k2, self.q12 - k2 * self.w12), (k1, 0.0)]


def series_deflection(pad_curve, ballast_curve, P):
    """Rail displacement (m) of a pad and a ballast law in series under support load P (N)."""
    return pad_curve.deflection(P) + ballast_curve.deflection(P)


def applicability_limit(law, pad_curve, ballast_curve, tolerance=0.05, p_max=None):
    """Largest rail displacement up to which the trilinear law holds, m.

    The trilinear ``q(w)`` is compared with the series combination of the nonlinear
    pad and ballast curves. Just above ``w23`` the corners of the bilinear fits can
    still put the error beyond the bound (as near ``w = 0``), so the range of
    applicability is the interval of ``w > w23`` on which the relative error of ``q``
    stays within ``tolerance`` and that contains the best-fitting point above ``w23``;
    the limit is its upper end. Returns ``inf`` when the error stays within the
    tolerance up to the support load ``p_max`` (default 40× the second transition load).
    """
    tolerance = positive("tolerance", tolerance)
    p23 = law.q23 * law.d
    p_max = 40 * p23 if p_max is None else p_max

    def excess(P):
        w = series_deflection(pad_curve, ballast_curve, P)
        return np.abs(law.load(w) * law.d - P) / P - tolerance

    P = np.geomspace(p23 * 1.0001, p_max, 4000)
    e = excess(P)
    best = int(np.argmin(e))
    bad = np.nonzero(e[best:] > 0)[0]
    if bad.size == 0:
        return np.inf
    i = best + bad[0]
    p_lim = brentq(excess, P[i - 1], P[i], xtol=1e-9 * P[i]) if i > 0 else P[0]
    return float(series_deflection(pad_curve, ballast_curve, p_lim))


def equivalent_rms_error(law, pad_curve, ballast_curve, q_max, n=2001):
    """rms error of the trilinear law against the nonlinear series law, fraction of ``q_max``.

    Sampled uniformly in support load over ``0 <= P <= q_max`` (N per support).
    """
    P = np.linspace(0.0, q_max, n)
    w = series_deflection(pad_curve, ballast_curve, P)
    return float(np.sqrt(np.mean((law.load(w) * law.d - P) ** 2)) / q_max)
