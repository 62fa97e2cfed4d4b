"""Independent second methods, used only by the tests.

Nothing here imports the solver it checks: the transfer-matrix receptance propagates
the state vector with matrix exponentials of the companion matrix; the static
equilibrium is solved by finite differences of the nonlinear beam equation.
"""
import numpy as np
from scipy.linalg import expm, solve_banded


def companion(lam):
    """``y' = A y`` for ``y = (W, W', W'', W''')`` and ``W'''' = lam W``."""
    A = np.zeros((4, 4), dtype=complex)
    A[0, 1] = A[1, 2] = A[2, 3] = 1
    A[3, 0] = lam
    return A


def transfer_matrix_receptance(lams, lengths, EI):
    """Point receptance of a symmetric segmented beam, one frequency.

    ``lams``: ``W'''' = lam W`` per zone from the load outward (last semi-infinite);
    the outer zone's state is a combination of its two decaying eigenvectors (the
    eigenvalues of the companion matrix with negative real part; on the imaginary axis
    the one with negative imaginary part), propagated back to x = 0.
    """
    ev, vec = np.linalg.eig(companion(lams[-1]))
    key = ev.real - 1e-9 * np.abs(ev) * (ev.imag < 0)
    keep = np.argsort(key)[:2]
    Y = vec[:, keep]
    for lam, L in zip(lams[-2::-1], lengths[::-1]):
        Y = expm(-companion(lam) * L) @ Y
    # W'(0) = 0, EI W'''(0) = 1/2
    M = np.array([Y[1], Y[3] * EI])
    c = np.linalg.solve(M, np.array([0.0, 0.5]))
    return (Y[0] @ c)


def fd_equilibrium(load_law, EI, Q, length=15.0, h=2.5e-3, iters=100):
    """Finite-difference static deflection of a half beam, ``EI w'''' + q(w) = Q δ``.

    ``load_law(w) -> (q, dq/dw)``. Symmetry at x = 0 (even extension, the point load
    spread over one cell of the full beam), ``w = w'' = 0`` at ``x = length``.
    Returns ``(x, w)``.
    """
    n = int(round(length / h))
    x = np.arange(n) * h  # node n (x = length) is w = 0
    w = np.zeros(n)
    c = EI / h ** 4
    for _ in range(iters):
        q, dq = load_law(w)
        ab = _banded(c, dq)
        # banded storage: a[i, j] is ab[2 + i - j, j]
        # even extension at x = 0 (w[-1] = w[1], w[-2] = w[2]): rows 0 and 1
        ab[1, 1] += -4 * c  # a[0, 1] = -8c
        ab[0, 2] += c       # a[0, 2] = 2c
        ab[2, 1] += c       # a[1, 1] = 7c
        # far end (w[n] = 0, w[n+1] = -w[n-1]): a[n-1, n-1] = 5c
        ab[2, n - 1] -= c
        rhs = np.zeros(n)
        rhs[0] = Q / h
        resid = _apply(c, w) + q - rhs
        dw = solve_banded((2, 2), ab, -resid)
        w = w + dw
        if np.max(np.abs(dw)) < 1e-15:
            break
    return x, w


def _banded(c, dq):
    """Banded storage of ``c D4 + diag(dq)`` (interior stencil 1, -4, 6, -4, 1)."""
    n = dq.size
    ab = np.zeros((5, n))
    ab[0, 2:] = c
    ab[1, 1:] = -4 * c
    ab[2, :] = 6 * c + dq
    ab[3, :-1] = -4 * c
    ab[4, :-2] = c
    return ab


def _apply(c, w):
    """``EI D4 w`` with the boundary extensions of :func:`fd_equilibrium`."""
    ext = np.concatenate([[w[2], w[1]], w, [0.0, -w[-1]]])
    return c * (ext[:-4] - 4 * ext[1:-3] + 6 * ext[2:-2] - 4 * ext[3:-1] + ext[4:])


# --- inputs computed from the parameter file's numbers (tomllib, nothing from railtrack) ----

import json  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

from scipy.integrate import quad  # noqa: E402
from scipy.optimize import brentq, fsolve, minimize_scalar  # noqa: E402

MODELS = Path(__file__).resolve().parent.parent / "models"


def read_toml(path=None):
    """The parameter file as a dict (default ``models/uic60_cfr.toml``)."""
    return tomllib.loads(Path(path or MODELS / "uic60_cfr.toml").read_text())


def read_causal(path=None):
    """``models/causal.json`` as a dict."""
    return json.loads(Path(path or MODELS / "causal.json").read_text())


class Track:
    """Rail, sleeper and wheel numbers of the parameter file, SI units."""

    def __init__(self, p=None):
        p = read_toml() if p is None else p
        self.p = p
        self.EI = p["rail"]["E"] * p["rail"]["I"]
        self.m = p["rail"]["m"]
        self.d = p["sleeper"]["bay"]
        self.ms = p["sleeper"]["mass"] / 2 / self.d  # half a sleeper per bay, per rail
        self.M = p["wheel"]["mass"]
        self.Q = p["operation"]["load"]
        self.V = p["operation"]["speed_kmh"] / 3.6
        self.q_max = p["fit"]["q_max"]
        self.n = p["fit"]["samples"]


def pad_deflection(p, pad, Q):
    """``u = Q/K_r + δ tanh(Q/Q_c)`` per limit curve; medium = mean deflection at equal load."""
    if pad == "medium":
        return (pad_deflection(p, "soft", Q) + pad_deflection(p, "stiff", Q)) / 2
    c = p["pad"][pad]
    return Q / c["K_r"] + c["delta"] * np.tanh(Q / c["Q_c"])


def ballast_deflection(p, Q):
    return (Q / p["ballast"]["C_H"]) ** (2 / 3)


def bilinear_fit(deflection, q_max, n):
    """Least-squares ``(k_e, k_r, u0)`` of ``Q(u)`` sampled uniformly in u over 0..u(q_max).

    Each sample's load by bracketing root finding; for fixed u0 the stiffnesses are
    linear least squares; u0 by a scan over the sample points and a bounded search.
    """
    u = np.linspace(0, deflection(q_max), n)
    Q = np.array([0.0] + [brentq(lambda q: deflection(q) - ui, 0, 10 * q_max, xtol=1e-12)
                          for ui in u[1:-1]] + [q_max])

    def solve(u0):
        X = np.column_stack([np.minimum(u, u0), np.maximum(u - u0, 0)])
        k, res, *_ = np.linalg.lstsq(X, Q, rcond=None)
        return k, float(np.sum((X @ k - Q) ** 2))

    scan = [solve(x)[1] for x in u[1:-1]]
    i = 1 + int(np.argmin(scan))
    u0 = minimize_scalar(lambda x: solve(x)[1], bounds=(u[i - 1], u[i + 1]), method="bounded",
                         options={"xatol": 1e-15}).x
    (ke, kr), sse = solve(u0)
    return ke, kr, u0, np.sqrt(sse / n) / q_max


def trilinear(p, pad):
    """Equivalent law of MODEL.md section 2 from the parameter file: a dict of its numbers."""
    t = Track(p)
    kpe, kpr, up0, err_p = bilinear_fit(lambda Q: pad_deflection(p, pad, Q), t.q_max, t.n)
    kbe, kbr, ub0, err_b = bilinear_fit(lambda Q: ballast_deflection(p, Q), t.q_max, t.n)
    d = t.d
    k1e, k1r, k2e, k2r = kpe / d, kpr / d, kbe / d, kbr / d
    Pp, Pb = kpe * up0, kbe * ub0  # transition loads per support
    pad_first = Pp <= Pb
    middle = (k1r, k2e) if pad_first else (k1e, k2r)

    def w_of(P):  # series deflection of the two bilinear laws, per support load P
        up = P / kpe if P <= Pp else up0 + (P - Pp) / kpr
        ub = P / kbe if P <= Pb else ub0 + (P - Pb) / kbr
        return up + ub

    def ser(a, b):
        return a * b / (a + b)

    P12, P23 = min(Pp, Pb), max(Pp, Pb)
    return dict(k1e=k1e, k1r=k1r, k2e=k2e, k2r=k2r, k1=ser(k1e, k2e), k2=ser(*middle),
                k3=ser(k1r, k2r), q12=P12 / d, q23=P23 / d, w12=w_of(P12), w23=w_of(P23),
                zones=[(k1r, k2r), middle, (k1e, k2e)], rms_pad=err_p, rms_ballast=err_b,
                fit_pad=(kpe, kpr, up0), fit_ballast=(kbe, kbr, ub0))


def trilinear_load(law, w):
    """``q(w)`` of a :func:`trilinear` dict (slope k1 continued below w12)."""
    w = np.asarray(w, dtype=float)
    return np.where(w < law["w12"], law["k1"] * w,
                    np.where(w < law["w23"], law["q12"] + law["k2"] * (w - law["w12"]),
                             law["q23"] + law["k3"] * (w - law["w23"])))


def damping_factor(p, layer, law, omega, pad="medium", causal=None):
    """``K*/K`` of layer ``"pad"`` or ``"ballast"`` under ``law`` (MODEL.md section 4 / 7)."""
    omega = np.asarray(omega, dtype=float)
    eta = p["damping"][layer]["eta"]
    if law == "hysteretic":
        return np.full(omega.shape, 1 + 1j * eta)
    if law == "viscous":  # Kelvin–Voigt: loss factor eta at f_viscous
        return 1 + 1j * eta * omega / (2 * np.pi * p["damping"][layer]["f_viscous"])
    if law == "undamped":
        return np.ones(omega.shape, dtype=complex)
    c = (causal or read_causal())["variants"][pad][layer]  # generalised Maxwell
    jwt = 1j * omega[..., None] * np.array(c["tau"])
    return c["g0"] + (np.array(c["g"]) * jwt / (1 + jwt)).sum(-1)


def foundation(omega, kI, kII, ms, fI=1.0, fII=1.0):
    """Pad, sleeper mass, ballast in series: ``s = kI*(kII* − ms ω²)/(kI* + kII* − ms ω²)``."""
    a, b = kI * fI, kII * fII
    return a * (b - ms * omega ** 2) / (a + b - ms * omega ** 2)


def hertz_constant_ref(R1, R2, E, nu):
    """``C_c`` of ``F = C_c δ^1.5`` for two bodies of curvature 1/R1, 1/R2 (crossed), by
    the potential-theory integrals of the elliptical Hertz pressure (Johnson §3.4):
    with ``p = p0 sqrt(1 − x²/a² − y²/b²)``, ``F = 2π a b p0/3`` and
    ``δ = p0 a b/(2E*) ∫ dw/√((a²+w)(b²+w)w)``, ``A = p0 a b/(2E*) ∫ dw/((a²+w)√(...))``,
    ``B`` likewise; ``1/E* = 2(1 − ν²)/E``. Solved for unit load by ``fsolve``.
    """
    Es = E / (2 * (1 - nu ** 2))
    A, B = 1 / (2 * R1), 1 / (2 * R2)

    def I(a, b, ka, kb):  # w = (a s)²: no singularity at w = 0, s of order 1
        def f(s):
            wa, wb = a * a * (1 + s * s), b * b + (a * s) ** 2
            return 2 * a / np.sqrt(wa * wb) / wa ** ka / wb ** kb
        return quad(f, 0, np.inf, epsabs=0, epsrel=1e-13, limit=400)[0]

    def eqs(x):
        a, b = np.exp(x)
        c = 3 / (2 * np.pi * a * b) * a * b / (2 * Es)  # p0 a b/(2E*) at F = 1
        return [c * I(a, b, 1, 0) / A - 1, c * I(a, b, 0, 1) / B - 1]

    a0 = (3 / (4 * Es * (A + B))) ** (1 / 3)  # sphere of the mean curvature
    a, b = np.exp(fsolve(eqs, np.log([a0, a0]), xtol=1e-13))
    delta = 3 / (2 * np.pi * a * b) * a * b / (2 * Es) * I(a, b, 0, 0)
    return delta ** -1.5


def rational_band_integral(A, Oc, Or, lo, hi):
    """``∫ A Ωc²/((Ω²+Ωr²)(Ω²+Ωc²)) dΩ`` over [lo, hi], by partial fractions."""
    def d_atan(a):  # arctan(hi/a) − arctan(lo/a) without cancellation at large Ω
        return np.arctan((hi - lo) / a / (1 + hi * lo / a ** 2))
    return A * Oc ** 2 * (d_atan(Or) / Or - d_atan(Oc) / Oc) / (Oc ** 2 - Or ** 2)


def power_band_integral(A, n, O0, lo, hi):
    """``∫ A (Ω/Ω0)^(−n) dΩ`` over [lo, hi] (n ≠ 1)."""
    return A * O0 ** n * (hi ** (1 - n) - lo ** (1 - n)) / (1 - n)


def tabulated_band_integral(wavelength, level_db, lo, hi):
    """``∫ S dΩ`` over [lo, hi] (rad/m) of an EN 15610 1/3-octave level table (dB re 1 µm):
    bands of centre wavelength 10^(x/10) m, PSD constant in each band, ``S = r_rms²/ΔΩ``
    with edges ``Ω_c 10^(∓0.05)``; beyond the table the levels continue the end bands'
    slope in dB per band. Summed band by band over the overlap with [lo, hi]."""
    x = np.rint(10 * np.log10(np.asarray(wavelength, dtype=float)))
    L = np.asarray(level_db, dtype=float)
    o = np.argsort(x)
    x, L = x[o], L[o]

    def level(xb):
        if xb < x[0]:
            return L[0] + (L[1] - L[0]) * (xb - x[0])
        if xb > x[-1]:
            return L[-1] + (L[-1] - L[-2]) * (xb - x[-1])
        return L[int(np.nonzero(x == xb)[0][0])]

    x_lo = int(np.floor(10 * np.log10(2 * np.pi / hi))) - 1  # short wavelengths: high Ω
    x_hi = int(np.ceil(10 * np.log10(2 * np.pi / lo))) + 1
    total = 0.0
    for xb in range(x_lo, x_hi + 1):
        Oc = 2 * np.pi / 10 ** (xb / 10)
        a, b = Oc * 10 ** -0.05, Oc * 10 ** 0.05
        overlap = min(b, hi) - max(a, lo)
        if overlap > 0:
            total += 1e-12 * 10 ** (level(xb) / 10) / (b - a) * overlap
    return total


def beam_point_receptance(lam, EI):
    """Closed form ``W(0)/F`` of an infinite beam with ``W'''' = lam W`` (one zone, any complex
    ``lam``): with the two decaying roots r1, r2 of ``r⁴ = lam``, ``α = −1/(2 EI r1 r2 (r1 + r2))``.
    On the imaginary axis (no damping) the root −i k (outgoing wave for exp(+iωt)) is kept."""
    lam = np.asarray(lam, dtype=complex)
    q = lam ** 0.25
    roots = np.stack([q * 1j ** k for k in range(4)], -1)
    key = roots.real + 1e-12 * np.abs(roots) * (roots.imag > 0)  # on the axis: −ik first
    r = np.take_along_axis(roots, np.argsort(key, -1)[..., :2], -1)
    return -1 / (2 * EI * r[..., 0] * r[..., 1] * (r[..., 0] + r[..., 1]))


def max_rel(a, b):
    """Largest relative deviation ``max |a/b − 1|`` (b the reference)."""
    return float(np.max(np.abs(np.asarray(a) / np.asarray(b) - 1)))


def fd_equilibrium_line(load_law, EI, positions, loads, margin=15.0, h=2.5e-3, iters=100):
    """Finite-difference static deflection of the whole beam under point loads.

    ``EI w'''' + q(w) = Σ Q_j δ(x - x_j)`` on a grid of spacing ``h`` through
    ``positions[0]`` (every position must lie on it), each load on one cell;
    ``w = w'' = 0`` at ``margin`` beyond the outermost loads. Newton on the nonlinear
    law ``load_law(w) -> (q, dq/dw)``. Returns ``(x, w)`` at the interior nodes.
    """
    positions = np.asarray(positions, dtype=float)
    k = np.rint((positions - positions[0]) / h).astype(int)
    assert np.allclose(k * h, positions - positions[0], atol=1e-9), "loads off the grid"
    lo = k.min() - int(round(margin / h))
    hi = k.max() + int(round(margin / h))
    x = positions[0] + np.arange(lo + 1, hi) * h  # w = 0 at lo and hi
    n = x.size
    rhs = np.zeros(n)
    np.add.at(rhs, k - lo - 1, np.asarray(loads, dtype=float) / h)
    c = EI / h ** 4
    w = np.zeros(n)
    for _ in range(iters):
        q, dq = load_law(w)
        ab = _banded(c, dq)
        ab[2, 0] -= c  # w'' = 0 at both ends: ghost node = minus the first interior node
        ab[2, n - 1] -= c
        ext = np.concatenate([[-w[0], 0.0], w, [0.0, -w[-1]]])
        d4 = c * (ext[:-4] - 4 * ext[1:-3] + 6 * ext[2:-2] - 4 * ext[3:-1] + ext[4:])
        dw = solve_banded((2, 2), ab, -(d4 + q - rhs))
        w = w + dw
        if np.max(np.abs(dw)) < 1e-15:
            break
    return x, w


def fd_wheel_deflections(law, EI, positions, loads):
    """Rail deflection under each wheel, m, by :func:`fd_equilibrium_line` on a trilinear
    law ``law`` (its ``load(w)``, ``slopes`` and breakpoints ``w12``, ``w23``)."""
    k1, k2, k3 = law.slopes

    def q(w):
        return law.load(w), np.where(w < law.w12, k1, np.where(w < law.w23, k2, k3))

    x, w = fd_equilibrium_line(q, EI, positions, list(loads))
    return np.interp(positions, x, w)
