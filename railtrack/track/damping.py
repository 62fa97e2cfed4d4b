"""Damping laws of an elastic layer: the complex stiffness factor ``K*(ω)/K``.

Three laws, all for ``exp(+i ω t)``:

``hysteretic``
    ``1 + i η``: constant loss factor, the paper's law. Not causal (it has no
    time-domain counterpart), so the frequency domain only.
``viscous``
    Kelvin–Voigt ``1 + i η ω/ω_v``: the loss factor equals η at ``f_v`` only.
``causal``
    Generalised Maxwell (Prony series) ``g0 + Σ g_k iωτ_k/(1 + iωτ_k)`` with
    ``g_k >= 0``: a spring in parallel with spring–dashpot branches, hence causal and
    passive. Its loss factor can follow η over a band, at the price of stiffness
    dispersion (Kramers–Kronig).
"""
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import nnls

from ..errors import ParameterError, positive, require

__all__ = ["LAWS", "Maxwell", "LayerDamping", "fit_maxwell"]

LAWS = ("hysteretic", "causal", "viscous")


@dataclass(frozen=True)
class Maxwell:
    """Generalised Maxwell factor ``g0 + Σ g_k iωτ_k/(1 + iωτ_k)`` (dimensionless)."""

    g0: float
    """Static factor (ω → 0)."""
    g: tuple
    """Branch strengths, >= 0."""
    tau: tuple
    """Branch relaxation times, s, > 0."""

    def __post_init__(self):
        require(len(self.g) == len(self.tau), "Maxwell: g and tau must have equal length")
        require(self.g0 > 0 and all(x >= 0 for x in self.g) and all(t > 0 for t in self.tau),
                "Maxwell: g0 must be > 0, branch strengths g >= 0 and times tau > 0")

    def factor(self, omega):
        """``K*(ω)/K`` at angular frequencies ``omega`` (rad/s), any shape."""
        w = np.asarray(omega, dtype=float)[..., None]
        jwt = 1j * w * np.asarray(self.tau)
        return self.g0 + (np.asarray(self.g) * jwt / (1 + jwt)).sum(-1)

    def to_dict(self):
        return {"g0": self.g0, "g": list(self.g), "tau": list(self.tau)}


def fit_maxwell(eta, f_lo, f_hi, n_branches=8):
    """Generalised Maxwell law whose loss factor follows ``η`` over ``[f_lo, f_hi]``.

    A causal law with a constant loss factor must stiffen with frequency
    (Kramers–Kronig): the target is the constant-Q factor
    ``(1 + iη) (ω/ω_c)^(2 arctan(η)/π)``, equal to ``1 + iη`` at the band's geometric
    centre ``ω_c``. Relaxation frequencies are log-spaced over the band widened by a
    factor 3 each side; the strengths follow from non-negative least squares on the
    relative complex error, so the law is passive by construction.

    Parameters
    ----------
    eta : float
        Target loss factor.
    f_lo, f_hi : float
        Band, Hz.
    n_branches : int
        Number of Maxwell branches.
    """
    eta = positive("eta", eta)
    require(0 < f_lo < f_hi, f"fit band must satisfy 0 < f_lo < f_hi, got {f_lo}, {f_hi}")
    f = np.geomspace(f_lo, f_hi, 200)
    target = (1 + 1j * eta) * (f / np.sqrt(f_lo * f_hi)) ** (2 * np.arctan(eta) / np.pi)
    tau = 1 / (2 * np.pi * np.geomspace(f_lo / 3, f_hi * 3, n_branches))
    jwt = 1j * 2 * np.pi * f[:, None] * tau
    basis = np.hstack([np.ones((f.size, 1)), jwt / (1 + jwt)]) / np.abs(target)[:, None]
    rel = target / np.abs(target)
    x, _ = nnls(np.vstack([basis.real, basis.imag]), np.concatenate([rel.real, rel.imag]))
    x[0] = max(x[0], 1e-6)
    return Maxwell(float(x[0]), tuple(map(float, x[1:])), tuple(map(float, tau)))


@dataclass(frozen=True)
class LayerDamping:
    """Damping of one elastic layer under each law."""

    eta: float
    """Hysteretic loss factor (dimensionless)."""
    f_viscous: float = 100.0
    """Frequency at which the viscous law's loss factor equals ``eta``, Hz."""
    causal: Maxwell = field(default=None)
    """Causal law; required only when ``causal`` is asked for."""

    def __post_init__(self):
        require(np.isfinite(self.eta) and self.eta >= 0,
                f"loss factor eta must be finite and >= 0, got {self.eta!r}")
        positive("f_viscous", self.f_viscous, "Hz")

    def factor(self, law, omega):
        """``K*(ω)/K`` of this layer under ``law`` at ``omega`` (rad/s), complex array."""
        omega = np.asarray(omega, dtype=float)
        if law == "hysteretic":
            return np.full(omega.shape, 1 + 1j * self.eta)
        if law == "viscous":
            return 1 + 1j * self.eta * omega / (2 * np.pi * self.f_viscous)
        if law == "causal":
            if self.causal is None:
                raise ParameterError("damping law 'causal' has no parameters in this "
                                     "parameter set; run 'railtrack calibrate-causal'")
            return self.causal.factor(omega)
        if law == "undamped":
            return np.ones(omega.shape, dtype=complex)
        raise ParameterError(f"unknown damping law {law!r}; allowed: {', '.join(LAWS)}")
