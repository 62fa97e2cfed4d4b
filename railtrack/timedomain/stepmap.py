"""Linearised closed-loop step maps of the coupling schemes: stability and accuracy before a run.

Each coupling scheme of :mod:`railtrack.timedomain.cosim`, with the Hertz law linearised about the
static load (``ΔF = k_H δ``), is a linear map of its state from one communication point to
the next, ``z_{k+1} = M z_k + N ρ_{k+1}`` (``ρ`` the roughness samples it uses). The map is
built here from railtrack's own fitted model (analysis before the run; the coupling itself
talks to the track through FMI only):

* ``ρ(M) ≥ 1`` (spectral radius): the step diverges: refused, naming the largest stable step;
* ``(e^{iωh} I − M)⁻¹ N``: the steady discrete response to harmonic roughness, whose force
  phasor against the continuous ``H_Q(ω)`` of the same fitted model is the scheme's error
  at that step and frequency (amplitude and phase, ``|H_h/H − 1|``).

The plant is the fitted track (``x``, ``n`` states) and the rigid wheel (``Δu``, ``u'``),
both driven by the dynamic contact force ``ΔF``; a force polynomial over the step
``ΔF(t0 + τ) = Σ_j a_j τ^j/j!`` moves it exactly by ``Φ z + Σ_j Γ_j a_j`` (augmented
matrix exponential). Conventions of the force phasor: ``explicit`` and ``midpoint`` hold
the force over the step, its phasor is taken at mid-step; ``hermite`` has the force at the
communication points.
"""
import numpy as np
from scipy.linalg import expm

from ..errors import ParameterError, require
from ..statespace.siso import polynomial_hold  # noqa: F401  (public here since before)

__all__ = ["SCHEMES", "polynomial_hold", "plant", "step_map", "spectral_radius",
           "force_response", "step_error", "stability_limit", "largest_step", "R10_STEPS"]

SCHEMES = ("hermite", "midpoint", "explicit")
"""Coupling schemes: the default first."""

R10_STEPS = np.array([float(f"{m}e{e}") for e in range(-7, -2)
                      for m in (1, 1.25, 1.6, 2, 2.5, 3.2, 4, 5, 6.3, 8)] + [1e-2])
"""Candidate steps (s) when ``--step`` is left out: the R10 series 1e-7 … 1e-2 s."""


def plant(ss, wheel_mass, rate_extra=None):
    """Track and wheel as one system driven by ``ΔF``: state ``(x, Δu, u')``.

    Returns ``(A, B, c_delta, c_rate, d_rate)``: the dynamic contact compression is
    ``c_delta · z`` and its rate ``c_rate · z + d_rate ΔF`` (roughness not included).
    ``rate_extra`` (n,): a further term ``rate_extra · x`` of the rail velocity (a rolling
    wheel: the convection ``(V/d) C'(ξ) x``, :mod:`railtrack.timedomain.rolling`).
    """
    n = ss.order
    A = np.zeros((n + 2, n + 2))
    A[:n, :n] = ss.A
    A[n, n + 1] = 1.0
    B = np.concatenate([ss.B, [0.0, -1.0 / wheel_mass]])
    c_delta = np.concatenate([-ss.C, [1.0, 0.0]])
    c_rate = np.concatenate([-ss.C @ ss.A, [0.0, 1.0]])
    if rate_extra is not None:
        c_rate[:n] -= rate_extra
    return A, B, c_delta, c_rate, -float(ss.C @ ss.B)


_MAPS = {}  # step maps made in this process (the step choice and the guards ask again)


def step_map(ss, wheel_mass, k_contact, h, scheme, rate_extra=None):
    """:func:`_step_map`, remembered for the same model, wheel, contact, step and scheme
    (a copy returned each time)."""
    key = (ss.A.tobytes(), ss.B.tobytes(), ss.C.tobytes(), float(wheel_mass),
           float(k_contact), float(h), scheme,
           None if rate_extra is None else np.asarray(rate_extra, dtype=float).tobytes())
    M, N, row, fr, shift = _remembered(key, lambda: _step_map(ss, wheel_mass, k_contact, h,
                                                               scheme, rate_extra))
    return M.copy(), N.copy(), row.copy(), fr.copy(), shift


def _step_map(ss, wheel_mass, k_contact, h, scheme, rate_extra=None):
    """``(M, N, force_row, shift)`` of one scheme at step ``h`` (s) (``rate_extra``: as
    :func:`plant`).

    ``z_{k+1} = M z_k + N ρ_k`` with the roughness sample ``ρ_k`` taken ``shift`` steps
    after ``t_k``: explicit ``r(t_k)`` (0), midpoint ``r(t_k + h/2)`` (0.5), hermite
    ``(r, r')`` at ``t_{k+1}`` (1). The force is ``force_row @ z_k + f_r ρ_k`` (held
    schemes) or ``force_row @ z_k`` (hermite).
    """
    require(scheme in SCHEMES, f"--scheme must be one of {', '.join(SCHEMES)}, got {scheme!r}")
    A, B, cd, cr, dr = plant(ss, wheel_mass, rate_extra)
    m = A.shape[0]
    k = k_contact
    order = 3 if scheme == "hermite" else 0
    Phi, Gam = polynomial_hold(A, B, h, order)
    if scheme == "explicit":
        # ΔF_k = k (cd z_k + r_k), held: z_{k+1} = Φ z + Γ0 ΔF_k
        M = Phi + k * np.outer(Gam[:, 0], cd)
        N = k * Gam[:, :1]
        return M, N, k * cd, np.array([k]), 0.0
    if scheme == "midpoint":
        # ΔF_k = k (cd z + h/2 (cr z + dr ΔF_{k-1}) + r(t_k + h/2)); state (z, ΔF_{k-1})
        row = np.concatenate([k * (cd + 0.5 * h * cr), [k * 0.5 * h * dr]])
        M = np.zeros((m + 1, m + 1))
        M[:m, :m] = Phi
        M[:m] += np.outer(Gam[:, 0], row)
        M[m] = row
        N = np.concatenate([k * Gam[:, 0], [k]])[:, None]
        return M, N, row, np.array([k]), 0.5
    # hermite: state (z, ΔF, G); Taylor coefficients a = T0 (ΔF0, G0) + T1 (ΔF1, G1)
    T0 = np.array([[1.0, 0.0], [0.0, 1.0], [-6 / h ** 2, -4 / h], [12 / h ** 3, 6 / h ** 2]])
    T1 = np.array([[0.0, 0.0], [0.0, 0.0], [6 / h ** 2, -2 / h], [-12 / h ** 3, 6 / h ** 2]])
    P0, P1 = Gam @ T0, Gam @ T1                     # z1 = Φ z0 + P0 f0 + P1 f1
    Cm = np.vstack([cd, cr])                        # (δ, δ') = Cm z + E f + ρ
    E = np.array([[0.0, 0.0], [dr, 0.0]])
    # f1 = k (Cm z1 + E f1 + ρ1)  →  S f1 = k Cm (Φ z0 + P0 f0) + k ρ1
    S = np.eye(2) - k * (Cm @ P1 + E)
    L = np.linalg.solve(S, k * np.hstack([Cm @ Phi, Cm @ P0]))  # (2, m + 2)
    Lr = np.linalg.solve(S, k * np.eye(2))
    M = np.zeros((m + 2, m + 2))
    M[:m, :m], M[:m, m:] = Phi, P0
    M[:m] += P1 @ L
    M[m:] = L
    N = np.vstack([P1 @ Lr, Lr])
    row = np.zeros(m + 2)
    row[m] = 1.0
    return M, N, row, np.zeros(2), 1.0


def spectral_radius(ss, wheel_mass, k_contact, h, scheme):
    """Spectral radius of the linearised step map (< 1: the step is stable)."""
    M = step_map(ss, wheel_mass, k_contact, h, scheme)[0]
    return float(np.abs(np.linalg.eigvals(M)).max())


def force_response(ss, wheel_mass, k_contact, h, scheme, f):
    """Steady force phasor per metre of harmonic roughness, N/m, at frequencies ``f`` (Hz).

    ``r = e^{iωt}``; explicit and midpoint: the held force assigned to mid-step;
    hermite: the force at the communication points.
    """
    M, N, row, fr, shift = step_map(ss, wheel_mass, k_contact, h, scheme)
    om = 2 * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
    I = np.eye(M.shape[0])
    out = np.empty(om.size, dtype=complex)
    for i, w in enumerate(om):
        z1 = np.exp(1j * w * h)
        rho = np.array([1.0, 1j * w]) if scheme == "hermite" else np.array([1.0])
        rho = rho * np.exp(1j * w * h * shift)          # roughness sample of step k → k + 1
        Z = np.linalg.solve(z1 * I - M, N @ rho)         # z_k = Z e^{iωkh}
        if scheme == "hermite":
            out[i] = Z[row.argmax()]
        else:  # ΔF_k = row z_k + fr r(t_k + shift h), held; phasor at t_k + h/2
            out[i] = (row @ Z + fr[0] * np.exp(1j * w * h * shift)) * np.exp(-0.5j * w * h)
    return out


def _reference(ss, wheel_mass, k_contact, f):
    """Continuous ``H_Q`` of the same fitted model and linear contact, N/m."""
    om = 2 * np.pi * np.asarray(f, dtype=float)
    alpha = ss(1j * om)
    return 1.0 / (-1.0 / (wheel_mass * om ** 2) + alpha + 1.0 / k_contact)


def step_error(ss, wheel_mass, k_contact, h, scheme, f):
    """``|H_h(f)/H_Q(f) − 1|``: the scheme's relative error at step ``h``, shape of ``f``."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    return np.abs(force_response(ss, wheel_mass, k_contact, h, scheme, f)
                  / _reference(ss, wheel_mass, k_contact, f) - 1)


def stability_limit(ss, wheel_mass, k_contact, scheme, h_max=1e-2, h_min=1e-7):
    """Largest step (s, 3 significant digits) below which the scheme is stable, or ``None``
    when it is stable at every step up to ``h_max``."""
    hs = np.geomspace(h_min, h_max, 41)
    rho = np.array([spectral_radius(ss, wheel_mass, k_contact, h, scheme) for h in hs])
    bad = np.nonzero(rho >= 1)[0]
    if bad.size == 0:
        return None
    i = bad[0]
    if i == 0:
        return 0.0
    lo, hi = hs[i - 1], hs[i]
    while hi / lo > 1.001:
        mid = np.sqrt(lo * hi)
        if spectral_radius(ss, wheel_mass, k_contact, mid, scheme) >= 1:
            hi = mid
        else:
            lo = mid
    return float(f"{lo:.3g}")


def largest_step(ss, wheel_mass, k_contact, scheme, f_top, tolerance=0.01, f_low=None):
    """Largest R10 step (s) that is stable and holds ``tolerance`` at every frequency of a
    log grid ``f_low … f_top`` Hz (``f_low`` default ``f_top``: one frequency).

    Raises :class:`ParameterError` when no candidate step holds the tolerance.
    """
    freqs = np.array([f_top]) if f_low is None else np.geomspace(f_low, f_top, 12)
    for h in R10_STEPS[::-1]:
        if f_top >= 0.5 / h:  # the excitation must lie below the step's Nyquist frequency
            continue
        if spectral_radius(ss, wheel_mass, k_contact, h, scheme) >= 1:
            continue
        if step_error(ss, wheel_mass, k_contact, h, scheme, freqs).max() <= tolerance:
            return float(h)
    raise ParameterError(f"--tolerance {tolerance} cannot be met at {f_top:.6g} Hz by the "
                         f"{scheme} scheme with any step from {R10_STEPS[0]:g} s")


# --- several wheels on one rail: the hermite step map of N wheels on an N-port track ----------

def polynomial_hold_ports(A, B, h, order=3):
    """:func:`polynomial_hold` for ``B`` (n, N): ``Gam`` shape (n, order + 1, N)."""
    n, N = B.shape
    m = order + 1
    aug = np.zeros((n + m * N, n + m * N))
    aug[:n, :n] = A * h
    for k in range(N):
        c = n + m * k
        aug[:n, c] = B[:, k] * h
        aug[c + np.arange(m - 1), c + 1 + np.arange(m - 1)] = h
    E = expm(aug)
    return E[:n, :n], E[:n, n:].reshape(n, N, m).transpose(0, 2, 1)


def _bogie_key(ss, wheel_mass, k_contact, h, *more):
    return ("bogie", ss.A.tobytes(), ss.B.tobytes(), ss.C.tobytes(), float(wheel_mass),
            float(k_contact), float(h), *more)


def _remembered(key, make):
    """``make()``, remembered under ``key`` in :data:`_MAPS`."""
    got = _MAPS.get(key)
    if got is None:
        if len(_MAPS) >= 256:
            _MAPS.clear()
        got = _MAPS[key] = make()
    return got


def bogie_step_map(ss, wheel_mass, k_contact, h):
    """:func:`_bogie_step_map`, remembered as :func:`step_map` is (a copy each time)."""
    got = _remembered(_bogie_key(ss, wheel_mass, k_contact, h),
                      lambda: _bogie_step_map(ss, wheel_mass, k_contact, h))
    return got[0].copy(), got[1].copy()


def _bogie_step_map(ss, wheel_mass, k_contact, h):
    """``(M, N)`` of the hermite scheme for N wheels (linearised contacts ``k_contact``,
    N/m) on the N-port fitted track ``ss`` (:class:`railtrack.statespace.mimo.MatrixStateSpace`).

    State ``(x, Δu, u', ΔF, Ḟ)`` (sizes n, N, N, N, N); roughness sample
    ``(r_j, r'_j)`` at ``t_{k+1}``: ``z_{k+1} = M z_k + N ρ_{k+1}``. One wheel: the
    hermite map of :func:`step_map`.
    """
    A0, B0, C0 = ss.A, ss.B, ss.C
    n, N = B0.shape
    m = n + 2 * N
    A = np.zeros((m, m))
    A[:n, :n] = A0
    A[n:n + N, n + N:] = np.eye(N)
    B = np.vstack([B0, np.zeros((N, N)), -np.eye(N) / wheel_mass])
    cd = np.hstack([-C0, np.eye(N), np.zeros((N, N))])
    cr = np.hstack([-C0 @ A0, np.zeros((N, N)), np.eye(N)])
    Phi, Gam = polynomial_hold_ports(A, B, h)
    T0 = np.array([[1.0, 0.0], [0.0, 1.0], [-6 / h ** 2, -4 / h], [12 / h ** 3, 6 / h ** 2]])
    T1 = np.array([[0.0, 0.0], [0.0, 0.0], [6 / h ** 2, -2 / h], [-12 / h ** 3, 6 / h ** 2]])
    P0 = np.hstack([np.einsum("nik,i->nk", Gam, T0[:, c]) for c in (0, 1)])  # (m, 2N)
    P1 = np.hstack([np.einsum("nik,i->nk", Gam, T1[:, c]) for c in (0, 1)])
    Cm = np.vstack([cd, cr])
    E = np.zeros((2 * N, 2 * N))
    E[N:, :N] = -C0 @ B0
    S = np.eye(2 * N) - k_contact * (Cm @ P1 + E)
    L = np.linalg.solve(S, k_contact * np.hstack([Cm @ Phi, Cm @ P0]))
    Lr = np.linalg.solve(S, k_contact * np.eye(2 * N))
    M = np.zeros((m + 2 * N, m + 2 * N))
    M[:m, :m], M[:m, m:] = Phi, P0
    M[:m] += P1 @ L
    M[m:] = L
    return M, np.vstack([P1 @ Lr, Lr])


def bogie_spectral_radius(ss, wheel_mass, k_contact, h):
    """Spectral radius of :func:`bogie_step_map` (remembered: the step choice and the guard
    rails of one run ask twice)."""
    return _remembered(_bogie_key(ss, wheel_mass, k_contact, h, "rho"), lambda: float(
        np.abs(np.linalg.eigvals(bogie_step_map(ss, wheel_mass, k_contact, h)[0])).max()))


def bogie_step_error(ss, wheel_mass, k_contact, h, f, positions, speed):
    """Largest ``|H_h,j/H_j − 1|`` over the wheels at frequencies ``f`` (Hz): the discrete
    force response of each wheel to the roughness met with the delays ``x_j/V``, against
    the continuous coupled solve with the same fitted matrix (remembered, a copy each
    time)."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    x = np.asarray(positions, dtype=float)
    return _remembered(_bogie_key(ss, wheel_mass, k_contact, h, "error", f.tobytes(),
                                  x.tobytes(), float(speed)),
                       lambda: _bogie_step_error(ss, wheel_mass, k_contact, h, f, x,
                                                 speed)).copy()


def _bogie_step_error(ss, wheel_mass, k_contact, h, f, positions, speed):
    M, Nm = bogie_step_map(ss, wheel_mass, k_contact, h)
    N = ss.B.shape[1]
    m = M.shape[0] - 2 * N
    positions = np.asarray(positions, dtype=float)
    f = np.atleast_1d(np.asarray(f, dtype=float))
    alphas = ss(2j * np.pi * f)  # one eigendecomposition for all frequencies
    worst = []
    for fk, alpha in zip(f, alphas):
        w = 2 * np.pi * fk
        r = np.exp(1j * w * positions / speed)
        rho = np.concatenate([r, 1j * w * r]) * np.exp(1j * w * h)
        Z = np.linalg.solve(np.exp(1j * w * h) * np.eye(M.shape[0]) - M, Nm @ rho)
        ref = np.linalg.solve(alpha + np.eye(N) * (-1 / (wheel_mass * w * w) + 1 / k_contact), r)
        worst.append(float(np.max(np.abs(Z[m:m + N] / ref - 1))))
    return np.array(worst)


def bogie_largest_step(ss, wheel_mass, k_contact, f_top, positions, speed, tolerance=0.01,
                       f_low=None):
    """:func:`largest_step` of the N-wheel hermite scheme."""
    freqs = np.array([f_top]) if f_low is None else np.geomspace(f_low, f_top, 12)
    for h in R10_STEPS[::-1]:
        if f_top >= 0.5 / h:
            continue
        # the same choice as "stable, then within the tolerance", cheaper: the error at the
        # top frequency (where it is largest) first, the eigenvalues (the dearest part) only
        # of the step that holds the tolerance
        try:
            if bogie_step_error(ss, wheel_mass, k_contact, h, freqs[-1:], positions,
                                speed).max() > tolerance or bogie_step_error(
                    ss, wheel_mass, k_contact, h, freqs, positions, speed).max() > tolerance:
                continue
        except np.linalg.LinAlgError:  # a pole of the step map on the unit circle: unstable
            continue
        if bogie_spectral_radius(ss, wheel_mass, k_contact, h) < 1:
            return float(h)
    raise ParameterError(f"--tolerance {tolerance} cannot be met at {f_top:.6g} Hz by the "
                         f"hermite scheme for several wheels with any step from "
                         f"{R10_STEPS[0]:g} s")
