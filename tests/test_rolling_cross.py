"""The rolling wheel on a smooth rail against the independent moving-wheel FE track (MODEL.md 12).

railtrack's way: bay fits of the discrete receptance (common poles, blended over the bay)
and the moving static load δ(ξ; V) (a harmonic balance of the linearised track,
``railtrack.frequency.moving_load``), a native bay FMU built from them, the harness rolling
the wheel (``wheel_position = V t``) with the Hertz contact. The reference (``tests/moving_wheel_reference.py``): a rigid wheel
rolling on a long FE track (cubic-Lagrange Timoshenko rail, each support a bilinear pad and
ballast following its own preload, sleeper mass), Newmark with Newton on the contact. Both
get the same inputs: the per-support bilinear laws, the viscous law (dampers ``η k_t/ω_v``
on each layer's tangent), no rail loss (the FE track has none), the wheel mass and the
Hertz constant. Compared: the contact force's harmonics at V/d and 2V/d.
"""
import dataclasses

import numpy as np
import pytest

pytest.importorskip("fmpy")

from discrete_reference import Rail  # noqa: E402
from moving_wheel_reference import (Supports, harmonics, moving_load_lines,  # noqa: E402
                                    sleeper_passing_force)

PAD, BEAM = "medium", "timoshenko"
N_SETTLE, N_ANALYSE = 10, 6  # bays
STEPS_PER_BAY = 200


@pytest.fixture(scope="module")
def viscous_bay_fmu(tmp_path_factory):
    """Bay fits of the viscous, rail-loss-free track and a native FMI 2.0 bay FMU of them
    (its moving static load made with the same law)."""
    from railtrack.fmu.bay import build_bay_native
    from railtrack.resources import FMU_SRC
    from railtrack.statespace.bayfiles import bay_fit_document, discrete_family, make_bay_fits
    from railtrack.track.parameters import load_parameters
    p = dataclasses.replace(load_parameters(), eta_rail=0.0)
    fits, record = make_bay_fits(p, PAD, BEAM, family=discrete_family(p, PAD, BEAM,
                                                                      damping="viscous"))
    doc = bay_fit_document(p, PAD, BEAM, fits, record)
    path = build_bay_native(tmp_path_factory.mktemp("bay"), [doc], FMU_SRC, "2.0",
                            cross=False, params=p, damping="viscous")
    return p, fits, path


def _supports(p):
    v = p.variant(PAD)
    pad, bal = v.pad_fit.law, v.ballast_fit.law
    w_p = 2 * np.pi * p.pad_damping.f_viscous
    w_b = 2 * np.pi * p.ballast_damping.f_viscous
    sup = Supports((pad.k_elastic, pad.k_rigid, pad.u_transition),
                   (bal.k_elastic, bal.k_rigid, bal.u_transition),
                   p.pad_damping.eta / w_p, p.ballast_damping.eta / w_b, p.sleeper_mass / 2)
    return sup, Rail(p.EI, p.m, p.kappa * p.G * p.A, p.m * p.I / p.A, 0.0)


def _reference(p, speed):
    sup, rail = _supports(p)
    # 6 elements and 100 steps per bay: within 0.13 dB of the converged lines (the
    # reference's own convergence study, tests/test_moving_wheel_reference.py)
    return sleeper_passing_force(rail, p.d, sup, wheel_mass=p.wheel_mass, load=p.load,
                                 C_c=p.contact_constant, speed=speed, n_settle=N_SETTLE,
                                 n_analyse=N_ANALYSE, elements_per_bay=6, steps_per_bay=100,
                                 margin_bays=8, ramp_bays=4)["amplitude"]


@pytest.fixture(scope="module", params=[80.0, 160.0], ids=["80kmh", "160kmh"])
def lines(request, viscous_bay_fmu):
    """``(kmh, railtrack's, the FE track's)`` complex amplitudes of F at V/d, 2V/d."""
    from railtrack.timedomain.rolling import NoRoughness, RollingTrackFMU, simulate_rolling
    p, fits, path = viscous_bay_fmu
    kmh = request.param
    V = kmh / 3.6
    T = p.d / V
    track = RollingTrackFMU(path, PAD, speed=V)
    try:
        run = simulate_rolling(track, p, fits, NoRoughness(), (N_SETTLE + N_ANALYSE) * T, V,
                               step=T / STEPS_PER_BAY)
    finally:
        track.close()
    ours = harmonics(run.time, run.contact_force, 1 / T, (1, 2), N_SETTLE * T, N_ANALYSE)
    return kmh, ours, _reference(p, V)


def _db(a, b):
    return float(20 * np.log10(abs(a) / abs(b)))


def test_the_sleeper_passing_line_against_the_moving_wheel_fe_track(lines):
    """|F| at V/d on a smooth rail (issue 20: within 1 dB, must 2 dB). Measured: +0.26 dB
    at 80 km/h (5211 vs 5055 N), +0.10 dB at 160 km/h (2458 vs 2430 N); with the static
    load quasi-static (before the moving static load): −0.09 and +0.14 dB."""
    kmh, ours, ref = lines
    assert abs(_db(ours[0], ref[0])) < 0.5, (kmh, abs(ours[0]), abs(ref[0]))


SECOND_LIMIT_DB = {80.0: 2.0, 160.0: 0.5}
"""The issue's must at 80 km/h, where 1.2 dB is measured; a few times the measured at 160."""


def test_the_second_passing_harmonic_against_the_moving_wheel_fe_track(lines):
    """|F| at 2V/d. Measured: +1.20 dB at 80 km/h (203 vs 177 N), +0.06 dB at 160 km/h (890
    vs 884 N). With the static load quasi-static, ``w0(ξ)`` only, the 160 km/h line was
    4.55 dB low (524 N): under the load moving at 160 km/h the track's 154 Hz response to
    it is 3.9 dB above the quasi-static one, which the moving static load δ(ξ; V) of the
    bay FMU carries (docs/model.md 12; tests/test_moving_load.py). What is left at 80 km/h
    has another cause (the test below puts the FE track's own δ on the model: +1.22 dB)."""
    kmh, ours, ref = lines
    assert abs(_db(ours[1], ref[1])) < SECOND_LIMIT_DB[kmh], (kmh, abs(ours[1]), abs(ref[1]))


def _moving_static(p, speed):
    """``δ(ξ)`` of the bay FMU's moving static load at ``speed`` (a speed of its table), as
    a function of ξ (the series the FMU sums)."""
    from railtrack.fmu.bay import MOVING_SPEEDS, moving_static_table
    doc = {"pad": PAD, "beam": BEAM, "static_load": p.load}
    table = moving_static_table(p, doc, "viscous")
    j = int(np.argmin(np.abs(np.asarray(MOVING_SPEEDS) - speed)))
    assert abs(MOVING_SPEEDS[j] - speed) < 1e-9 * speed, "not a speed of the table"
    c = np.asarray(table["re"][j]) + 1j * np.asarray(table["im"][j])
    return lambda xi: np.real(np.exp(2j * np.pi * np.outer(xi, np.arange(c.size))) @ c)


def _scheduled_harmonic_balance(fits, p, speed, static_factor=None, n_harm=6, n_xi=576,
                                moving=None):
    """Steady contact-force harmonics of the bay-scheduled model (12.2) on a smooth rail,
    by harmonic balance: a second way to what the FMU and the harness step in time.

    With the Hertz law linearised (``k_H`` at Q) and the rigid wheel, (12.2) is a linear
    periodic system whose state equation does not depend on ξ; with
    ``F = Q + Σ F_k e^{ikΩt}`` (Ω = 2πV/d, ξ = Vt/d) its steady state is

        (1/k_H − 1/(M k²Ω²)) F_k + Σ_{n≠0} α_{k−n}(nΩ) F_n = −w0_k,  0 < |k| ≤ n_harm,

    ``α_m(ω)`` the m-th Fourier coefficient over the bay of the frozen receptance
    ``C(ξ)(iω − A)⁻¹B`` and ``w0_k`` that of ``w0(ξ)`` (midpoint rule on ``n_xi``
    positions). ``static_factor`` ``{m: complex}`` multiplies ``w0_m`` (and its conjugate
    ``w0_{−m}``). Returns complex (n_harm,): peak-amplitude phasors of harmonics 1…n_harm,
    the convention of ``moving_wheel_reference.harmonics``.
    """
    Om = 2 * np.pi * speed / p.d
    ks = [k for k in range(-n_harm, n_harm + 1) if k != 0]
    xi = (np.arange(n_xi) + 0.5) / n_xi
    R = fits.receptance(np.array(ks) * Om / (2 * np.pi), xi)  # (n_xi, 2 n_harm)
    E = {m: np.exp(-2j * np.pi * m * xi) for m in range(-2 * n_harm, 2 * n_harm + 1)}
    alpha = np.array([[np.mean(R[:, j] * E[k - n]) for j, n in enumerate(ks)] for k in ks])
    w0 = fits.static_deflection(xi) + (0.0 if moving is None else moving(xi))
    w0k = np.array([np.mean(w0 * E[k]) for k in ks])
    for m, c in (static_factor or {}).items():
        w0k[ks.index(m)] *= c
        w0k[ks.index(-m)] *= np.conj(c)
    k_H = 1.5 * p.contact_constant ** (2 / 3) * p.load ** (1 / 3)
    wheel = 1 / (p.wheel_mass * (np.array(ks) * Om) ** 2)
    Fk = np.linalg.solve(np.diag(1 / k_H - wheel) + alpha, -w0k)
    return np.array([2 * Fk[ks.index(k)] for k in range(1, n_harm + 1)])


def test_the_rolled_lines_are_the_scheduled_models_harmonic_balance(lines, viscous_bay_fmu):
    """The FMU + harness's lines at V/d and 2V/d against the harmonic balance of the same
    model (12.2) with the FMU's moving static load: the time stepping, the hermite coupling
    with its ξ-dependent constants, the FMU's blend and its series of δ add nothing to the
    model's own steady state. Measured |ours/HB − 1| (complex): 80 km/h 7.4e-5 (V/d),
    1.2e-2 (2V/d; in magnitude 5.5e-3: the rest is the Hertz law's curvature, linearised
    here, on the 5 kN line at V/d); 160 km/h 3.8e-4, 9.6e-4."""
    kmh, ours, _ = lines
    p, fits, _ = viscous_bay_fmu
    hb = _scheduled_harmonic_balance(fits, p, kmh / 3.6, moving=_moving_static(p, kmh / 3.6))[:2]
    err = np.abs(ours / hb - 1)
    assert np.all(err < [1e-3, 3e-2]), (kmh, np.abs(ours), np.abs(hb), err)


def test_the_quasi_static_load_is_what_the_model_misses(lines, viscous_bay_fmu):
    """Why the moving static load is needed. The FE track under a constant force moving at V
    (``moving_load_lines``; the method checked against the periodic moving Green's function
    in test_moving_wheel_reference) gives the rail's harmonics under the moving static
    load; the model takes them quasi-static (its ``w0(ξ)``, the FE statics' V → 0 limit
    ``static``). Measured ratio moving/static: 80 km/h +0.26 dB (V/d), −0.36 dB (2V/d);
    160 km/h −0.19 dB, +3.80 dB. Putting that ratio on the model's ``w0_m`` (m = 1, 2) in its
    harmonic balance: 160 km/h −0.12 dB (V/d, 2396 vs 2430 N), −0.22 dB (2V/d, 862 vs
    884 N) from the FE wheel; 80 km/h +0.20 dB, +1.22 dB (203 vs 177 N: what is left at
    80 km/h has another cause, within the issue's must)."""
    kmh, _, ref = lines
    p, fits, _ = viscous_bay_fmu
    sup, rail = _supports(p)
    ml = moving_load_lines(rail, p.d, sup, load=p.load, speed=kmh / 3.6)
    ratio = ml["moving"] / ml["static"]
    hb = _scheduled_harmonic_balance(fits, p, kmh / 3.6, {1: ratio[0], 2: ratio[1]})[:2]
    db = 20 * np.log10(np.abs(hb / ref))
    tol = [0.6, 0.6] if kmh == 160.0 else [0.6, 2.0]
    assert np.all(np.abs(db) < tol), (kmh, np.abs(hb), np.abs(ref), db,
                                      20 * np.log10(np.abs(ratio)))
    if kmh == 160.0:  # the moving static load's 2V/d response is well above the quasi-static
        assert 20 * np.log10(abs(ratio[1])) > 2.5, ratio
