"""Self-checks of the moving-wheel references (tests/moving_wheel_reference.py, the FE
time-domain run; tests/moving_wheel_floquet.py, the periodic harmonic balance).

Each check holds a reference against something independent of it: the FE statics of
``discrete_reference``; its own static solve (V → 0); the exact periodic receptance of
``discrete_reference_periodic`` and ``fe_harmonic`` on the preloaded track (wheel held,
harmonic roughness); the energy balance of the undamped system; its own convergence in
time step and mesh; and the two methods against each other on uniform supports.
Inputs: UIC 60 of the issue (Timoshenko, κ = 0.4), d = 0.577 m, the per-support bilinear
laws of ``railtrack characteristics`` (medium pad, ballast), half a 268 kg sleeper, wheel
1307.52 kg, 100 kN, Hertz for R = 0.5 m on a 0.3 m crown, the viscous law (η at 100 Hz).
Measured agreements are written next to each tolerance.
"""
import numpy as np
import pytest

from discrete_reference import fe_harmonic, fe_static, series_bilinear, uic60
from discrete_reference_periodic import periodic_receptance
from moving_wheel_reference import (Supports, Track, energy, harmonics, linear_supports,
                                    moving_load_lines, run, sleeper_passing_force)
from reference import hertz_constant_ref

D = 0.577
PAD = (32791783.851915646, 255875563.56561947, 0.00030463316216293944)  # medium
BALLAST = (23591219.944380112, 55784936.95206194, 0.0004120676999180004)
W_REF = 2 * np.pi * 100.0  # the viscous law's loss factor holds at 100 Hz
TAU_P, TAU_B = 0.25 / W_REF, 1.0 / W_REF
MS, MW, Q = 134.0, 1307.5211027447444, 100e3
RAIL = uic60(eta=0.0)
MEDIUM = Supports(PAD, BALLAST, TAU_P, TAU_B, MS)


@pytest.fixture(scope="module")
def C_c():
    # Love's integrals (reference.py); the library's to 1.1e-15 (test_interaction checks it);
    # k_H = 1.5 C_c^{2/3} Q^{1/3} = 1.4624 GN/m at 100 kN, as `railtrack frf` reports
    return hertz_constant_ref(0.5, 0.3, 210e9, 0.3)


@pytest.mark.parametrize("xi", [0.0, 0.5])
def test_static_start_against_fe_static(xi):
    tr = Track(RAIL, D, MEDIUM, 40, 40, 12)
    U, st = tr.static(xi * D, Q)
    ref = fe_static(RAIL, D, series_bilinear(PAD, BALLAST)[0], xi * D, Q)
    # sleeper DOFs and a uniform mesh against the series law on fe_static's mesh:
    # measured 2.6e-12 / 2.3e-12; the 1.387 / 1.432 mm
    assert abs(tr.rail_w(U, xi * D) / ref["w0"] - 1) < 1e-10
    assert abs(tr.rail_w(U, xi * D) * 1e3 - (1.387 if xi == 0 else 1.432)) < 6e-4
    assert st[4].sum() == (3 if xi == 0 else 4)  # supports past the pad's transition


def test_quasi_static_roll_follows_w0(C_c):
    """V → 0: the contact force is the load and the rail under the wheel is the static
    w0(ξ) of the reference's own static solve, along the half bay (symmetric)."""
    tr = Track(RAIL, D, MEDIUM, 10, 11, 8)
    err = []
    for V in (0.1, 0.05):
        n_steps = int(round(0.5 * D / V / 2e-3))
        rec = run(tr, wheel_mass=MW, load=Q, C_c=C_c, speed=V, x0=0.0, t_end=0.5 * D / V,
                  dt=2e-3, record_every=n_steps // 48)
        w0 = np.array([tr.rail_w(tr.static(x, Q)[0], x) for x in rec["x"]])
        span = w0.max() - w0.min()  # 45.0 µm from above a sleeper to mid-span
        err.append((np.max(np.abs(rec["F"] / Q - 1)), np.max(np.abs(rec["w"] - w0)) / span))
    err = np.array(err)
    # measured V = 0.1 / 0.05 m/s (every step): |F/Q − 1| ≤ 2.9e-4 / 1.3e-4,
    # |w − w0| ≤ 4.5e-3 / 2.2e-3 of the span (median 6.6e-5 / 3.0e-5); the peaks are at
    # the element crossings (w is C0 between the cubic elements: the contact's rate V w'
    # jumps there), so the misfit falls as V
    assert np.all(err[1] < [4e-4, 6e-3]) and np.all(err[0] / err[1] > 1.6), err
    assert rec["x"][-1] / D > 0.49


def support_dynamic(nu):
    """Uniform support of the elastic parts with the viscous dampers, at ν (rad/s, any
    sign): k_p*(k_b* − m_s ν²)/(k_p* + k_b* − m_s ν²), k* = k(1 + iντ)."""
    P = PAD[0] * (1 + 1j * nu * TAU_P)
    B = BALLAST[0] * (1 + 1j * nu * TAU_B)
    return P * (B - MS * nu**2) / (P + B - MS * nu**2)


@pytest.mark.parametrize("f,xi,settle", [(200.0, 0.5, 0.06), (600.0, 0.0, 0.04)])
def test_stationary_wheel_reproduces_the_frozen_frf(C_c, f, xi, settle):
    """Wheel held at ξ on uniform linear supports, harmonic roughness r0 sin ωt (switched
    on over half the settle): the steady contact force is H_Q r0, H_Q = 1/(α_w + α_r + α_H),
    α_r the exact periodic receptance with the same damping (rail: Rayleigh b, i.e.
    η_r = ω b on E and G). Also checks the absorbing ends: 12 clear bays each side."""
    b = 0.02 / (2 * np.pi * 500.0)
    sup = linear_supports(PAD[0], BALLAST[0], TAU_P * PAD[0], TAU_B * BALLAST[0], MS)
    tr = Track(RAIL, D, sup, 24, 24, 8, rayleigh=(0.0, b), ramp_bays=12,
               ramp_a=2 * np.pi * 100 * 2, ramp_b=2 / (2 * np.pi * 1000))
    w = 2 * np.pi * f
    r0, t_on = 1e-6, settle / 2

    def rough(t, x):
        return r0 * np.sin(w * t) * (1.0 if t >= t_on else (1 - np.cos(np.pi * t / t_on)) / 2)

    n_per, T = 20, 1 / f
    settle = np.ceil(settle / T) * T
    rec = run(tr, wheel_mass=MW, load=Q, C_c=C_c, speed=0.0, x0=xi * D,
              t_end=settle + n_per * T, dt=T / 200, roughness=rough)
    c = harmonics(rec["t"], rec["F"] - Q, f, [1], settle, n_per)[0]
    F_td = c * 1j  # r = r0 sin ωt = Re(−i r0 e^{iωt}): the force per r0 e^{iωt}
    rail = uic60(eta=w * b)
    a_r = periodic_receptance([f], rail, D, support_dynamic(w), xi * D, [xi * D])[0][0, 0]
    kH = 1.5 * C_c ** (2 / 3) * Q ** (1 / 3)
    H = 1 / (-1 / (MW * w**2) + a_r + 1 / kH)
    # measured |F/(H r0) − 1|: 200 Hz mid-span 2.2e-4 (5.3e-5 with Δt/2: Newmark's h²),
    # 600 Hz above a sleeper 1.0e-4 (the ends: 1.8e-4 with 20 clear bays)
    assert abs(F_td / (H * r0) - 1) < 1e-3, F_td / (H * r0)


def test_stationary_wheel_on_the_preloaded_track(C_c):
    """The same on the bilinear supports under 100 kN (3 pads and 3 ballast beds past
    their transition, above a sleeper): the time-domain layers ``B(u) + τ k_t u̇`` about
    their preload against ``fe_harmonic`` of ``discrete_reference`` on the supports
    linearised from ``fe_static`` and ``series_bilinear`` (not this module's statics)."""
    f, xi, settle, b = 300.0, 0.0, 0.04, 0.02 / (2 * np.pi * 500.0)
    tr = Track(RAIL, D, MEDIUM, 24, 24, 8, rayleigh=(0.0, b), ramp_bays=12,
               ramp_a=2 * np.pi * 100 * 2, ramp_b=2 / (2 * np.pi * 1000))
    w, r0, t_on, T = 2 * np.pi * f, 1e-6, settle / 2, 1 / f

    def rough(t, x):
        return r0 * np.sin(w * t) * (1.0 if t >= t_on else (1 - np.cos(np.pi * t / t_on)) / 2)

    rec = run(tr, wheel_mass=MW, load=Q, C_c=C_c, speed=0.0, x0=xi * D,
              t_end=settle + 20 * T, dt=T / 200, roughness=rough)
    F_td = 1j * harmonics(rec["t"], rec["F"] - Q, f, [1], settle, 20)[0]
    law, layers = series_bilinear(PAD, BALLAST)
    st = fe_static(RAIL, D, law, xi * D, Q)
    _, _, prig, brig = layers(st["R_supports"])
    kp = np.where(prig, PAD[1], PAD[0])
    kb = np.where(brig, BALLAST[1], BALLAST[0])
    nb = (len(kp) - 1) // 2

    def supports(omega, k):  # fe_static's 2·40 + 1 supports, unloaded beyond
        inside = np.abs(k) <= nb
        i = np.clip(k + nb, 0, 2 * nb)
        om = omega[:, None]
        P = np.where(inside, kp[i], PAD[0])[None] * (1 + 1j * om * TAU_P)
        B = np.where(inside, kb[i], BALLAST[0])[None] * (1 + 1j * om * TAU_B)
        return P * (B - MS * om**2) / (P + B - MS * om**2)

    a_r = fe_harmonic([f], uic60(eta=w * b), D, supports, xi * D, [xi * D], n_bays=300,
                      elements_per_bay=12)["alpha"][0, 0]
    kH = 1.5 * C_c ** (2 / 3) * Q ** (1 / 3)
    H = 1 / (-1 / (MW * w**2) + a_r + 1 / kH)
    # measured 5.1e-5; no branch changes under the 1 µm roughness
    assert prig.sum() == 3 and brig.sum() == 3 and rec["branch_chatter"] == 0
    assert abs(F_td / (H * r0) - 1) < 5e-4, F_td / (H * r0)


@pytest.fixture(scope="module")
def rolls(C_c):
    """160 km/h, medium pad, 100 kN: the reference at three resolutions (short runs)."""
    kw = dict(wheel_mass=MW, load=Q, C_c=C_c, speed=160 / 3.6, n_settle=8, n_analyse=6,
              margin_bays=8, ramp_bays=4)
    out = {}
    for epb, spb in ((6, 100), (6, 200), (10, 200)):
        out[epb, spb] = sleeper_passing_force(RAIL, D, MEDIUM, elements_per_bay=epb,
                                              steps_per_bay=spb, **kw)["amplitude"]
    return out


def test_sleeper_passing_converges_in_step_and_mesh(rolls):
    a = {k: np.abs(v) for k, v in rolls.items()}
    dt_err = np.abs(a[6, 100] / a[6, 200] - 1)
    mesh_err = np.abs(a[6, 200] / a[10, 200] - 1)
    # measured: Δt halved 4.1e-4 / 1.1e-3, 6 → 10 elements per bay 2.4e-4 / 3.1e-4 (V/d,
    # 2V/d); 1 dB is 0.12 in amplitude
    assert np.all(dt_err < [2e-3, 5e-3]) and np.all(mesh_err < [1.5e-3, 2e-3]), (dt_err, mesh_err)
    # the line is there and well above what resolution changes: 2.4 kN at V/d
    assert 2000 < a[10, 200][0] < 3000 and 700 < a[10, 200][1] < 1100


def test_energy_balance_undamped(C_c):
    """No damping anywhere, linear supports, rolling at 160 km/h over 2 bays:
    E(t) − E(0) = −∫ F ḃ(x_c)ᵀU dt (the moving contact point's work), E = kinetic +
    strain + Hertz − Q u_w, checked on Newmark's discrete balance (the work summed in
    the step's cross-trapezoid form, exact for the trapezoidal rule; the Hertz potential's
    trapezoid error is what is left)."""
    sup = linear_supports(PAD[1], BALLAST[1], 0.0, 0.0, MS)
    V = 160 / 3.6
    tr = Track(RAIL, D, sup, 6, 8, 6)
    U0, _ = tr.static(0.0, Q)
    d0 = (Q / C_c) ** (2 / 3)
    E0 = energy(tr, U0, 0 * U0, tr.rail_w(U0, 0.0) + d0, 0.0, MW, Q, C_c, d0)
    res = []
    for spb in (100, 200):
        rec = run(tr, wheel_mass=MW, load=Q, C_c=C_c, speed=V, x0=0.0, t_end=2 * D / V,
                  dt=D / V / spb)
        U, Vel, _, uw, vw = rec["final"]
        E1 = energy(tr, U, Vel, uw, vw, MW, Q, C_c, rec["delta"][-1])
        kin = 0.5 * Vel @ (tr.M @ Vel) + 0.5 * MW * vw**2
        res.append((abs(E1 - E0 - rec["moving_work"]) / rec["moving_work"], kin,
                    rec["moving_work"]))
    # measured: work 0.500 / 0.511 J (the undamped track rings: the work and the
    # energy differ by 2 % between the steps, alike), kinetic energy 0.35 J at the end;
    # discrete balance residual 6.5e-6 / 4.9e-6 of the work
    for r, kin, W in res:
        assert r < 3e-5 and kin > 0.3 and 0.45 < W < 0.55, res


@pytest.mark.parametrize("kmh,n_settle,n_analyse", [(160.0, 24, 6), (80.0, 12, 4)])
def test_floquet_harmonic_balance_against_the_time_domain_fe(C_c, kmh, n_settle, n_analyse):
    """Uniform linear supports (the medium pad's and ballast's elastic parts):
    the sleeper-passing lines of the FE time-domain run against the harmonic balance with
    the periodic track's moving Green's function (moving_wheel_floquet), two methods
    that share only the lattice sums' closed form and the load/track data."""
    from moving_wheel_floquet import harmonic_balance
    b = 0.02 / (2 * np.pi * 500.0)
    V = kmh / 3.6

    hb = harmonic_balance(RAIL, D, support_dynamic, speed=V, wheel_mass=MW, load=Q, C_c=C_c, b=b,
                          n_harm=4, hertz="nonlinear", kmax=200.0, dk=0.05)["F"][:2]
    sup = linear_supports(PAD[0], BALLAST[0], TAU_P * PAD[0], TAU_B * BALLAST[0], MS)
    # the uniform soft track's wheel mode (≈ 30 Hz, ζ ≈ 0.1) settles slowly: 0.3 s
    fe = sleeper_passing_force(RAIL, D, sup, wheel_mass=MW, load=Q, C_c=C_c, speed=V,
                               rayleigh=(0.0, b), n_settle=n_settle, n_analyse=n_analyse,
                               elements_per_bay=6, steps_per_bay=100, margin_bays=8,
                               ramp_bays=4)["amplitude"]
    err = np.abs(fe / hb - 1)
    # measured |FE/HB − 1|, 160 km/h: V/d 1.4e-3 (644.05 / 643.96 N, phase 1.4e-3 rad),
    # 2V/d 7.9e-3 (207.0 / 208.6 N: the coarse FE here; 6e-4 with 8 elements per bay,
    # Δt = T/200, 30 settling bays); 80 km/h: 1.9e-3 (649.96 / 648.95 N), 6.4e-3
    # (123.2 / 124.0 N; 1.2e-3 refined)
    assert np.all(err < [5e-3, 2.5e-2]), (np.abs(fe), np.abs(hb))
    assert np.all(np.abs(np.angle(fe / hb)) < 1e-2), np.angle(fe / hb)
    assert 600 < abs(hb[0]) < 700  # the line is there: 644 / 649 N


@pytest.mark.parametrize("kmh", [80.0, 160.0])
def test_moving_load_lines_against_the_moving_green_function(kmh):
    """A constant force moving on uniform linear supports (the elastic parts, viscous
    dampers, no rail loss): the rail's harmonics under it from the FE run
    (``moving_load_lines``, ``constant_force``) against ``2 Q A_m(0)`` of the periodic
    track's moving Green's function. Measured |FE/Floquet − 1|: 80 km/h 2.6e-4 (V/d),
    8.5e-3 (2V/d); 160 km/h 3.3e-4, 5.7e-3; phases within 4.1e-3 rad. And the physics the
    bay-scheduled model leaves out (docs/model.md section 12): at 160 km/h the 2V/d line
    (154 Hz) under the moving load is 3.08 dB above its quasi-static value (2.70 vs
    1.90 µm; 80 km/h +0.21 dB)."""
    from moving_wheel_floquet import moving_receptance
    V = kmh / 3.6
    sup = linear_supports(PAD[0], BALLAST[0], TAU_P * PAD[0], TAU_B * BALLAST[0], MS)
    fe = moving_load_lines(RAIL, D, sup, load=Q, speed=V)
    ref = 2 * Q * moving_receptance(0.0, [1, 2], RAIL, D, support_dynamic, V, kmax=200.0,
                                    dk=0.05)
    err = np.abs(fe["moving"] / ref - 1)
    assert np.all(err < [1.5e-3, 2.5e-2]), (np.abs(fe["moving"]), np.abs(ref))
    assert np.all(np.abs(np.angle(fe["moving"] / ref)) < 1.5e-2)
    gain = np.abs(fe["moving"] / fe["static"])
    if kmh == 160.0:
        assert gain[1] > 1.3, gain


def test_a_frozen_track_misses_the_moving_static_load(C_c):
    """What a model that takes the track under the wheel as frozen at its place (the
    bay-scheduled model's structure, docs/model.md section 12) costs on uniform linear
    supports, by the periodic harmonic balance with the Green's function's speed set near 0
    in its dynamic terms, its static-load term or both (linearised Hertz, no rail loss).
    Measured against the moving one, 160 km/h, V/d and 2V/d: both frozen −0.52 and
    −3.16 dB; only the dynamic terms frozen −0.17 and −0.02 dB; only the static load's
    −0.35 and −3.12 dB: the 2V/d deficit is the static load taken as quasi-static."""
    from moving_wheel_floquet import harmonic_balance
    V = 160 / 3.6
    kw = dict(speed=V, wheel_mass=MW, load=Q, C_c=C_c, n_harm=4, kmax=200.0, dk=0.05)
    ref = np.abs(harmonic_balance(RAIL, D, support_dynamic, **kw)["F"][:2])

    def db(**frozen):
        F = harmonic_balance(RAIL, D, support_dynamic, **kw, **frozen)["F"][:2]
        return 20 * np.log10(np.abs(F) / ref)
    both = db(green_speed=1e-4, static_green_speed=1e-4)
    dynamic = db(green_speed=1e-4, static_green_speed=V)
    static = db(green_speed=V, static_green_speed=1e-4)
    assert both[1] < -2.5 and static[1] < -2.5, (both, static)
    assert np.all(np.abs(dynamic) < 0.5), dynamic
    assert abs(static[1] - both[1]) < 0.2, (both, static)


def test_moving_green_function_at_rest_is_the_bay_average():
    """V = 0: A_m(ω) is the m-th Fourier coefficient over the bay of the point receptance
    α(ξd, ξd; ω) (A_0 the bay average): the κ integral against periodic_receptance at 24
    positions."""
    from moving_wheel_floquet import moving_receptance
    b, f = 0.02 / (2 * np.pi * 500.0), 300.0
    w = 2 * np.pi * f

    a0 = moving_receptance(w, [0, 1], RAIL, D, support_dynamic, 0.0, b=b, kmax=200.0, dk=0.01)
    xi = np.arange(24) / 24
    rail = uic60(eta=w * b)
    alpha = np.array([periodic_receptance([f], rail, D, support_dynamic(w), x * D, [x * D],
                                          tol=1e-7)[0][0, 0] for x in xi])

    def coef(a, x, m):
        return np.mean(a * np.exp(-2j * np.pi * m * x))

    # the cusp of α above a support makes the trapezoid h²: Richardson from 12 and 24
    ref = [(4 * coef(alpha, xi, m) - coef(alpha[::2], xi[::2], m)) / 3 for m in (0, 1)]
    err = np.abs(a0 / ref - 1)
    # measured 4.6e-7 (m = 0), 6.0e-5 (m = 1); without Richardson (24 points) 2.9e-5 and
    # 3.8e-3
    assert err[0] < 5e-6 and err[1] < 5e-4, err
