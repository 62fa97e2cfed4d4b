"""Load-scheduled time-domain track model: any wheel load, slow load changes (MODEL.md 8).

    w(t) = w0(F̄(t)) + Σ_i λ_i(F̄(t)) y_i(t),   y_i = α_i * (F − F̄),

``F`` the total contact force, ``F̄`` a low-passed force, ``w0`` the nonlinear static
curve (:meth:`railtrack.statespace.loadfits.LoadFits.static_deflection`), ``α_i`` the grid fits and
``λ_i`` their blend weights at ``F̄`` (two neighbours non-zero, positive, sum 1). Every
grid model runs on the same input ``F − F̄``, so the weights may change freely without a
jump of any state: a change of ``F̄`` only re-weights outputs that all exist.

The two limits: for slow changes ``F − F̄`` is small and ``α_i(0) = dw0/dF``, so
``w ≈ w0(F̄) + w0'(F̄)(F − F̄) ≈ w0(F)`` (the first-order lag of the filter is corrected,
the error is ``½ w0'' (F − F̄)²``); for changes well above the filter, ``F̄`` stays put and
the response is the receptance at ``F̄``.

Filter: critically damped second order, ``F̄'' = ω_c² (F − F̄) − 2 ω_c F̄'``, ``f_c`` =
:data:`FILTER_HZ` = 2 Hz. Its impulse response ``ω_c² t e^{-ω_c t}`` is positive with unit
integral, so ``F̄`` is a weighted mean of past forces and never leaves their range (no
overshoot out of the served loads); at the wheel-on-track resonance (44 Hz) it passes
1/(1 + (44/2)²) = 0.2 % of the force, so dynamic forces barely move the schedule; a
load ramp of 8 s lags by ``2/ω_c`` = 0.16 s, which the dynamic part corrects as above.
``f_filter = 0`` freezes ``F̄`` at the initial load: today's fixed-load model.

Stepping: the filter and every grid model form one linear system with input ``F``;
its exact zero-order-hold discretisation (augmented matrix exponential) is exact for a
force held over the step. The weights and ``w0`` are evaluated at the end of the step.
"""
import numpy as np
from scipy.linalg import expm

from ..errors import number, require
from .loadfits import blend_weights

__all__ = ["FILTER_HZ", "ScheduledTrack", "simulate_scheduled"]

FILTER_HZ = 2.0


class ScheduledTrack:
    """Load-scheduled track stepped with a force held over each step.

    Parameters
    ----------
    fits : LoadFits
        Grid fits of one pad.
    h : float
        Step size, s.
    load : float
        Initial static load, N: the track starts at rest in equilibrium under it.
    f_filter : float
        Corner frequency of the load filter, Hz (0 freezes the schedule at ``load``).
    """

    def __init__(self, fits, h, load, f_filter=FILTER_HZ):
        self.fits = fits
        self.h = number("step size", h, "s")
        require(self.h > 0, f"step size must be > 0 s, got {h!r}")
        f_filter = number("f_filter", f_filter, "Hz")
        require(f_filter >= 0, f"f_filter must be >= 0 Hz, got {f_filter!r}")
        self.load = fits.check_load(load)
        wc = 2 * np.pi * f_filter
        Af = np.array([[0.0, 1.0], [-wc ** 2, -2 * wc]])
        Bf = np.array([0.0, wc ** 2])
        n = max(m.order for m in fits.models)
        g = len(fits.models)
        self.Phi_ff = self.Gam_f = None
        self.Phi_xf = np.zeros((g, n, 2))
        self.Phi_xx = np.zeros((g, n, n))
        self.Gam_x = np.zeros((g, n))
        self.C = np.zeros((g, n))
        self._A = np.zeros((g, n, n))
        self._B = np.zeros((g, n))
        for i, m in enumerate(fits.models):
            k = m.order
            M = np.zeros((3 + k, 3 + k))
            M[:2, :2], M[:2, -1] = Af, Bf
            M[2:2 + k, 0] = -m.B  # input of the grid model: F − F̄
            M[2:2 + k, 2:2 + k] = m.A
            M[2:2 + k, -1] = m.B
            E = expm(M * self.h)
            self.Phi_ff, self.Gam_f = E[:2, :2], E[:2, -1]
            self.Phi_xf[i, :k] = E[2:2 + k, :2]
            self.Phi_xx[i, :k, :k] = E[2:2 + k, 2:2 + k]
            self.Gam_x[i, :k] = E[2:2 + k, -1]
            self.C[i, :k] = m.C
            self._A[i, :k, :k], self._B[i, :k] = m.A, m.B
        self.reset()

    def reset(self):
        """At rest in equilibrium under the initial load."""
        self.xf = np.array([self.load, 0.0])
        self.x = np.zeros_like(self.Gam_x)
        self.time = 0.0

    @property
    def mean_load(self):
        """``F̄``, N."""
        return float(self.xf[0])

    def _blend(self):
        """``(j, λ)`` at the current ``F̄`` (clipped to the grid)."""
        j, lam = blend_weights(self.fits.loads, self.fits.origins, self.xf[0])
        return int(j), float(lam)

    def displacement(self):
        """Total rail displacement ``w`` (m) at the current time."""
        j, lam = self._blend()
        c, x = self.C[j:j + 2], self.x[j:j + 2]
        dyn = (1 - lam) * (c[0] @ x[0]) + lam * (c[1] @ x[1])
        return float(self.fits.static_deflection(self.xf[0]) + dyn)

    def velocity(self, force):
        """Rail velocity (m/s) under the force ``force`` (N) now.

        As the FMU's ``rail_velocity``: ``force`` = the force held over the step just
        taken gives the left limit at its end. A fit with ``C B != 0`` has a velocity
        that jumps with the force, and under a moving ``F̄`` the held force is a sawtooth
        against it: on a 10 kN/s ramp the end-of-step velocity is 1.3 % low at h = 1e-4 s
        (29 % at 1e-3 s); under harmonic forces at h = 1e-5 s it matches the rate of
        ``w`` to 0.05 %.

        ``w0'(F̄) F̄' + Σ λ_i C_i (A_i x_i + B_i (F − F̄))``; the term ``λ_i' y_i`` from
        the moving weights (``F̄'`` times the difference of neighbouring outputs) is left out.
        """
        j, lam = self._blend()
        u = force - self.xf[0]
        xd = (self._A[j:j + 2] @ self.x[j:j + 2, :, None])[..., 0] + self._B[j:j + 2] * u
        dyn = (1 - lam) * (self.C[j] @ xd[0]) + lam * (self.C[j + 1] @ xd[1])
        return float(self.fits.static_compliance(self.xf[0]) * self.xf[1] + dyn)

    def step(self, force):
        """Advance one step with ``force`` (N, total) held; returns ``w`` (m) at its end."""
        x = ((self.Phi_xx @ self.x[:, :, None])[..., 0] + self.Phi_xf @ self.xf
             + self.Gam_x * force)
        self.xf = self.Phi_ff @ self.xf + self.Gam_f * force
        self.x = x
        self.time += self.h
        return self.displacement()


def simulate_scheduled(fits, force, h, load=None, f_filter=FILTER_HZ):
    """Run :class:`ScheduledTrack` on a force history.

    ``force`` (N,), N, the force held over step k (from ``k h`` to ``(k+1) h``); ``load``
    the initial static load (default ``force[0]``). Returns ``(t, w, F̄)``: times
    ``(k+1) h`` (s), rail displacement (m) and filtered load (N) at the end of each step.
    """
    force = np.asarray(force, dtype=float)
    require(force.ndim == 1 and force.size > 0 and np.all(np.isfinite(force)),
            "force must be a non-empty 1-D array of finite values (N)")
    trk = ScheduledTrack(fits, h, force[0] if load is None else load, f_filter)
    w = np.empty(force.size)
    fbar = np.empty(force.size)
    for k, F in enumerate(force):
        w[k] = trk.step(F)
        fbar[k] = trk.mean_load
    return h * np.arange(1, force.size + 1), w, fbar

