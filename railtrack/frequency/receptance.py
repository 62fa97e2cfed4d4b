"""Rail receptance of the nonhomogeneous track with the sleeper mass layer (docs/model.md section 4).

Around the static state each zone has the tangent stiffness of each layer; with complex
layer stiffnesses ``k_I* = k_I F_I(ω)``, ``k_II* = k_II F_II(ω)`` the sleeper mass is
eliminated exactly:

    s_j(ω) = k_I* (k_II* - m_s ω²) / (k_I* + k_II* - m_s ω²),
    EI W'''' + (s_j - m ω²) W = F δ(x).

Vectorised over frequency: one batched solve of all the 10×10 systems.
"""
from dataclasses import dataclass

import numpy as np

from ..track.beam import solve_segmented
from ..track.equilibrium import equilibrium_of
from ..errors import ParameterError

CHUNK = 4096  # frequencies per batched solve

__all__ = ["Receptance", "check_frequencies", "foundation_stiffness", "wave_parameter",
           "receptance", "rail_receptance"]


def check_frequencies(f, name="frequency"):
    """Frequencies as a float array, all finite and > 0 Hz, else :class:`ParameterError`."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    if f.size == 0:
        raise ParameterError(f"{name}: need at least one value (finite, > 0 Hz)")
    bad = ~(np.isfinite(f) & (f > 0))
    if np.any(bad):
        raise ParameterError(f"{name} must be finite and > 0 Hz, got {f[bad][0]!r}")
    return f


def foundation_stiffness(omega, k_pad, k_ballast, ms, pad_factor, ballast_factor):
    """Dynamic stiffness ``s(ω)`` of pad, sleeper mass and ballast in series, N/m².

    ``k_pad``, ``k_ballast`` (N/m²) broadcast against ``omega`` (rad/s); the factors
    are ``K*/K`` per frequency.
    """
    kI = k_pad * pad_factor
    kII = k_ballast * ballast_factor
    inertia = ms * omega ** 2
    return kI * (kII - inertia) / (kI + kII - inertia)


def wave_parameter(f, EI, m, ms, zones, pad_factor, ballast_factor):
    """``lam = (m ω² - s_j(ω))/EI`` of the beam equation in each zone, 1/m⁴, shape (n, nz).

    ``f`` (Hz, shape (n,)); ``zones`` a sequence of ``(k_pad, k_ballast)`` (N/m²); the
    factors ``K*/K`` shape (n,).
    """
    omega = 2 * np.pi * np.asarray(f, dtype=float)
    k = np.asarray(zones, dtype=float)  # (nz, 2)
    s = foundation_stiffness(omega[:, None], k[:, 0], k[:, 1], ms,
                             np.asarray(pad_factor)[:, None], np.asarray(ballast_factor)[:, None])
    return (m * omega[:, None] ** 2 - s) / EI


@dataclass(frozen=True)
class Receptance:
    """Rail receptance at the load point."""

    f: np.ndarray
    """Frequencies, Hz, shape (n,)."""
    alpha: np.ndarray
    """Receptance W(0)/F, m/N, complex, shape (n,)."""
    pad_factor: np.ndarray
    """Pad ``K*(ω)/K``, shape (n,)."""
    ballast_factor: np.ndarray
    """Ballast ``K*(ω)/K``, shape (n,)."""
    damping: str
    """Damping law used."""


def receptance(f, EI, m, ms, zones, lengths, pad_factor, ballast_factor):
    """Receptance of the segmented track, m/N.

    Parameters
    ----------
    f : array_like, shape (n,)
        Frequencies, Hz (> 0).
    EI, m, ms : float
        Rail bending stiffness (N m²), rail and sleeper mass per length (kg/m).
    zones : sequence of (k_pad, k_ballast)
        Tangent layer stiffnesses from the load outward, N/m².
    lengths : array_like, shape (len(zones) - 1,)
        Lengths of the finite zones, m.
    pad_factor, ballast_factor : array_like, shape (n,)
        Layer stiffness factors ``K*/K``.
    """
    f = check_frequencies(f)
    lam = wave_parameter(f, EI, m, ms, zones, pad_factor, ballast_factor)
    lengths = np.asarray(lengths, dtype=float)
    # chunks keep the batched 10×10 systems in cache (large batches run ~1.5× slower)
    return np.concatenate([solve_segmented(lam[i:i + CHUNK], lengths, EI, 1.0).w0
                           for i in range(0, f.size, CHUNK)])


def rail_receptance(params, pad, f, damping="hysteretic", homogeneous=False, load=None,
                    equilibrium=None):
    """Rail receptance of a parameter set's pad variant (docs/model.md (4.7)).

    Parameters
    ----------
    params : TrackParameters
        Parameter set.
    pad : str, float or pad characteristic
        ``"soft"``, ``"medium"``, ``"stiff"``, a band position in [0, 1], or a curve.
    f : array_like, shape (n,)
        Frequencies, Hz (> 0).
    damping : {"hysteretic", "causal", "viscous", "undamped"}
        Damping law of both layers (docs/model.md (4.9)–(4.11)).
    homogeneous : bool
        Inner zone's stiffnesses everywhere (the paper's Figure 12 track).
    load : float, optional
        Static wheel load, N (default: the parameter set's).
    equilibrium : Equilibrium, optional
        Precomputed static state (skips its computation).

    Returns
    -------
    Receptance
        ``alpha`` (m/N, complex, shape (n,), ``Im <= 0`` when damped) and the layer
        damping factors at ``f``.
    """
    f = check_frequencies(f)
    eq = equilibrium if equilibrium is not None else equilibrium_of(params, pad, load)
    zones, lengths = eq.active_zones()
    if homogeneous:
        zones, lengths = [zones[0]], np.zeros(0)
    pd, bd = params.layer_damping(pad)
    omega = 2 * np.pi * f
    pf, bf = pd.factor(damping, omega), bd.factor(damping, omega)
    alpha = receptance(f, params.EI, params.m, params.ms, zones, lengths, pf, bf)
    return Receptance(f, alpha, pf, bf, damping)


