"""Several wheels on one rail: the coupled wheel–rail interaction and band spectra per wheel.

The N wheels (rigid masses, linearised Hertz contacts) meet the same roughness: wheel j
at ``x_j + V t``, so a harmonic roughness ``r_0 exp(iΩx)`` reaches wheel j as
``r_j = r_0 exp(iωx_j/V)``. With the rail receptance matrix ``α_R`` (docs/model.md section 9)

    (α_R + diag(α_w,j + α_H,j)) F = r,   W = α_R F,   U_j = -α_w,j F_j,

per metre of ``r_0``. Random roughness: the wheels see one process, delayed, so their
inputs are fully coherent (cross-spectral density ``S_r(ω) exp(iω(x_j - x_k)/V)``) and
the PSD of wheel j's quantity is ``|H_j(ω)|² S_r(ω)`` with ``H_j`` the FRF above, not the
sum of the wheels' separate contributions. Vectorised over frequency: one batched N×N
solve for the whole grid.
"""
from dataclasses import dataclass

import numpy as np

from ..errors import positive
from ..track.hertz import contact_stiffness
from .interaction import contact_eta
from .multiwheel import bogie_equilibrium_of, bogie_receptance
from .receptance import check_frequencies
from .roughness import psd_from_spec, temporal_psd
from .spectra import QUANTITIES, _integrate, _nodes, band_spectra, level_db, third_octave_bands
from ..units import resolve_speed

__all__ = ["BogieFRFs", "coupled_frfs", "bogie_frfs", "BogieBandSpectra", "quadrature_nodes",
           "bogie_band_spectra", "level_changes"]


@dataclass(frozen=True)
class BogieFRFs:
    """FRFs of each wheel per metre of roughness (as met by wheel 1 at x = 0)."""

    f: np.ndarray
    """Frequencies, Hz, shape (n,)."""
    contact_force: np.ndarray
    """F_j, N/m, shape (n, N)."""
    wheel_displacement: np.ndarray
    """U_j, m/m, shape (n, N)."""
    rail_displacement: np.ndarray
    """W_j, m/m, shape (n, N)."""
    positions: np.ndarray
    """Wheel positions, m, shape (N,)."""
    speed: float
    """Running speed, m/s."""
    wheel_mass: float
    contact_stiffness: np.ndarray
    """k_H per wheel, N/m, shape (N,)."""
    eta_contact: float

    def velocity(self, name):
        """Velocity FRF ``i ω H`` of ``wheel_displacement`` or ``rail_displacement``, (m/s)/m."""
        return 2j * np.pi * self.f[:, None] * getattr(self, name)


def coupled_frfs(f, alpha, positions, speed_ms, wheel_mass, k_H, eta_H=0.0):
    """Per-wheel FRFs from the receptance matrix ``alpha`` (m/N, shape (n, N, N)).

    ``k_H`` (N/m) scalar or per wheel; ``speed_ms`` (m/s) sets the roughness delay
    ``exp(iωx_j/V)`` between the wheels.
    """
    f = check_frequencies(f)
    positions = np.asarray(positions, dtype=float).reshape(-1)
    speed = positive("speed_ms", speed_ms, "m/s")
    wheel_mass = positive("wheel mass", wheel_mass, "kg")
    k_H = np.broadcast_to(np.asarray(k_H, dtype=float), positions.shape)
    for k in k_H:
        positive("contact stiffness", k, "N/m")
    omega = 2 * np.pi * f
    alpha_w = -1.0 / (wheel_mass * omega ** 2)  # (n,)
    alpha_h = 1.0 / (k_H * (1 + 1j * eta_H))  # (N,)
    A = alpha + np.eye(positions.size) * (alpha_w[:, None] + alpha_h)[:, None, :]
    r = np.exp(1j * omega[:, None] * positions / speed)
    F = np.linalg.solve(A, r[..., None])[..., 0]
    W = np.einsum("njk,nk->nj", alpha, F)
    return BogieFRFs(f, F, -alpha_w[:, None] * F, W, positions, speed, wheel_mass,
                     k_H.copy(), eta_H)


def bogie_frfs(params, pad, f, positions, damping="hysteretic", load=None, equilibrium=None,
               *, speed_kmh=None, speed_ms=None):
    """Per-wheel FRFs of a parameter set's pad variant under wheels at ``positions`` (m).

    Every wheel carries ``load`` (default: the parameter set's); the speed, from
    ``speed_kmh`` or ``speed_ms`` (default: the parameter set's), sets the roughness delay.
    """
    speed = resolve_speed(params.speed, speed_kmh, speed_ms, where="bogie_frfs")
    eq = equilibrium if equilibrium is not None else bogie_equilibrium_of(
        params, pad, positions, load)
    rec = bogie_receptance(params, pad, f, eq.positions, damping, equilibrium=eq)
    k_H = contact_stiffness(params.contact_constant, eq.loads)
    return coupled_frfs(rec.f, rec.alpha, eq.positions, speed, params.wheel_mass, k_H,
                        contact_eta(params, damping))


@dataclass(frozen=True)
class BogieBandSpectra:
    """Band rms of each wheel's response to random roughness; arrays shape (N, nb)."""

    band_centre: np.ndarray
    """Exact midband frequencies, Hz, shape (nb,)."""
    wheel_velocity_rms: np.ndarray
    """m/s."""
    rail_velocity_rms: np.ndarray
    """m/s."""
    contact_force_rms: np.ndarray
    """N."""
    roughness_rms: np.ndarray
    """m, shape (nb,) (the same for every wheel)."""
    positions: np.ndarray
    """Wheel positions, m, shape (N,)."""


def quadrature_nodes(lower, upper, spread, speed, n=48):
    """Gauss–Legendre nodes per band enough for the wheels' interference ripple.

    The FRFs oscillate in frequency with period ``V/spread`` Hz (``spread`` = distance
    between the outermost wheels, m): ``n`` nodes plus 2 per ripple of the widest band.
    """
    ripples = np.max(upper - lower) * spread / speed
    return _nodes(lower, upper, n + int(np.ceil(2 * ripples)))


def bogie_band_spectra(params, pad, positions, damping="hysteretic", f_lo=10.0, f_hi=1000.0,
                       load=None, equilibrium=None, psd=None, *, speed_kmh=None,
                       speed_ms=None):
    """1/3-octave spectra of each wheel's vibration velocity, rail velocity, contact force.

    The speed (``speed_kmh`` or ``speed_ms``) and ``psd`` (wavenumber PSD) default to
    the parameter set's; every wheel carries ``load`` (default: the parameter set's).
    """
    speed = resolve_speed(params.speed, speed_kmh, speed_ms, where="bogie_band_spectra")
    psd = psd_from_spec(params.roughness) if psd is None else psd
    eq = equilibrium if equilibrium is not None else bogie_equilibrium_of(
        params, pad, positions, load)
    centre, lower, upper = third_octave_bands(f_lo, f_hi)
    f, w = quadrature_nodes(lower, upper, np.ptp(eq.positions), speed)
    h = bogie_frfs(params, pad, f.ravel(), eq.positions, damping, equilibrium=eq,
                   speed_ms=speed)
    S = temporal_psd(psd, 2 * np.pi * f, speed)

    def rms(x):  # (n, N) -> (N, nb)
        return np.stack([_integrate(np.abs(x[:, j].reshape(f.shape)) ** 2 * S, w)
                         for j in range(x.shape[1])])

    return BogieBandSpectra(centre, rms(h.velocity("wheel_displacement")),
                            rms(h.velocity("rail_displacement")), rms(h.contact_force),
                            _integrate(S, w), eq.positions)


def level_changes(params, pad, positions, damping="hysteretic", load=None, f_lo=10.0,
                  f_hi=1000.0, psd=None, *, speed_kmh=None, speed_ms=None):
    """What the other wheels change: band level of each wheel minus the single wheel's, dB.

    Returns ``(band_centre, {quantity: array (N, nb)})`` for the quantities of
    :data:`railtrack.frequency.spectra.QUANTITIES` (same load, speed and roughness).
    """
    speed = resolve_speed(params.speed, speed_kmh, speed_ms, where="level_changes")
    bogie = bogie_band_spectra(params, pad, positions, damping, f_lo, f_hi, load, psd=psd,
                               speed_ms=speed)
    single = band_spectra(params, pad, damping, f_lo=f_lo, f_hi=f_hi, psd=psd, load=load,
                          speed_ms=speed)
    return bogie.band_centre, {q: level_db(getattr(bogie, q), q) - level_db(getattr(single, q), q)
                               for q in QUANTITIES}
