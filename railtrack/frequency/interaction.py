"""Wheel–rail interaction in the frequency domain (docs/model.md section 5).

Rigid wheel ``α_w = -1/(M_w ω²)``, linearised Hertz contact ``α_H = 1/(k_H (1 + i η_H))``
and the rail receptance ``α_r`` give, per metre of roughness,

    H_Q = 1/(α_w + α_r + α_H),   H_w = α_r H_Q,   H_u = -α_w H_Q.
"""
from dataclasses import dataclass

import numpy as np

from ..track.equilibrium import equilibrium_of
from ..errors import positive
from ..track.hertz import contact_stiffness
from .receptance import check_frequencies, rail_receptance

__all__ = ["FRFs", "wheel_rail_frfs", "track_frfs", "contact_eta"]


@dataclass(frozen=True)
class FRFs:
    """Frequency response functions per metre of roughness."""

    f: np.ndarray
    """Frequencies, Hz, shape (n,)."""
    contact_force: np.ndarray
    """H_Q, N/m."""
    wheel_displacement: np.ndarray
    """H_u, m/m."""
    rail_displacement: np.ndarray
    """H_w, m/m."""
    wheel_mass: float
    contact_stiffness: float
    eta_contact: float

    def velocity(self, name):
        """Velocity FRF ``i ω H`` of ``wheel_displacement`` or ``rail_displacement``, (m/s)/m."""
        return 2j * np.pi * self.f * getattr(self, name)


def wheel_rail_frfs(f, alpha_r, wheel_mass, k_H, eta_H=0.0):
    """FRFs per metre of roughness from the rail receptance (docs/model.md (5.1)–(5.3)).

    Parameters
    ----------
    f : array_like, shape (n,)
        Frequencies, Hz (> 0).
    alpha_r : array_like, shape (n,)
        Rail receptance at ``f``, m/N.
    wheel_mass : float
        Rigid wheel mass, kg.
    k_H : float
        Linearised contact stiffness, N/m.
    eta_H : float
        Contact loss factor (hysteretic law only; 0 otherwise).

    Returns
    -------
    FRFs
        ``contact_force`` (N/m), ``wheel_displacement`` and ``rail_displacement`` (m/m),
        each shape (n,).
    """
    f = check_frequencies(f)
    wheel_mass = positive("wheel mass", wheel_mass, "kg")
    k_H = positive("contact stiffness", k_H, "N/m")
    omega = 2 * np.pi * f
    alpha_w = -1.0 / (wheel_mass * omega ** 2)
    alpha_h = 1.0 / (k_H * (1 + 1j * eta_H))
    h_q = 1.0 / (alpha_w + alpha_r + alpha_h)
    return FRFs(f, h_q, -alpha_w * h_q, alpha_r * h_q, wheel_mass, k_H, eta_H)


def contact_eta(params, damping):
    """Contact loss factor used with a damping law: hysteretic only (docs/model.md section 5)."""
    return params.eta_contact if damping == "hysteretic" else 0.0


def track_frfs(params, pad, f, damping="hysteretic", equilibrium=None, load=None):
    """FRFs of a parameter set's pad variant under a static wheel load (docs/model.md (5.3)).

    Parameters
    ----------
    params : TrackParameters
        Parameter set (wheel mass, contact, static load).
    pad : str, float or pad characteristic
        Pad variant.
    f : array_like, shape (n,)
        Frequencies, Hz (> 0).
    damping : {"hysteretic", "causal", "viscous"}
        Damping law of both layers; the contact loss factor is used with
        ``"hysteretic"`` only (docs/model.md (5.5)).
    equilibrium : Equilibrium, optional
        Precomputed static state (its load is then the one used).
    load : float, optional
        Static wheel load, N (default: the parameter set's): the track is linearised at
        the equilibrium under it and the contact at its Hertz stiffness.

    Returns
    -------
    FRFs
        ``contact_force`` (N/m), ``wheel_displacement``, ``rail_displacement`` (m/m);
        ``velocity(name)`` gives (m/s)/m.
    """
    eq = equilibrium if equilibrium is not None else equilibrium_of(params, pad, load)
    rec = rail_receptance(params, pad, f, damping, equilibrium=eq)
    k_H = float(contact_stiffness(params.contact_constant, eq.load))
    return wheel_rail_frfs(rec.f, rec.alpha, params.wheel_mass, k_H, contact_eta(params, damping))
