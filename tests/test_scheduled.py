"""Load-scheduled track: slow load changes follow the nonlinear static curve, fast ones
see the receptance at the current load, and at the set's load it is today's model."""
import numpy as np
import pytest

from reference import fd_equilibrium
from railtrack.track.equilibrium import equilibrium_of, solve_equilibrium
from railtrack.errors import ParameterError
from railtrack.statespace.fits import load_fit, model_of
from railtrack.statespace.loadfits import LoadFits, read_load_fits
from railtrack.frequency.receptance import rail_receptance
from railtrack.statespace.scheduled import ScheduledTrack, simulate_scheduled
from railtrack.statespace.siso import zoh


@pytest.fixture(scope="module")
def medium(params):
    return LoadFits.from_document(read_load_fits(params, "medium"))


def ramp(h=1e-3):
    """100 kN held 0.5 s, down to 30 kN over 8 s, held 1 s: (t_k, F_k)."""
    t = np.arange(int(round(9.5 / h))) * h
    return t, np.interp(t, [0.0, 0.5, 8.5, 9.5], [100e3, 100e3, 30e3, 30e3])


@pytest.fixture(scope="module")
def ramp_run(medium):
    t, F = ramp()
    _, w, fbar = simulate_scheduled(medium, F, 1e-3)
    return F, w, fbar


def test_slow_ramp_follows_the_static_curve(params, ramp_run):
    """w(t) against the equilibrium solver's w0(F(t)) at 190 instants (every 0.05 s)."""
    F, w, fbar = ramp_run
    k = np.arange(0, F.size, 50)
    v = params.variant("medium")
    ref = np.array([solve_equilibrium(v.law, params.EI, F[i], w_limit=v.w_limit).w0
                    for i in k])
    rel = np.abs(w[k] / ref - 1)
    assert rel.max() <= 0.01, f"max {rel.max():.3%} at {F[k][np.argmax(rel)]:.0f} N"
    # away from the zone transitions (33-38 kN) the lag correction is far better
    away = np.abs(F[k] - 35.5e3) > 3e3
    assert rel[away].max() <= 1e-3, f"{rel[away].max():.3%}"
    # the filtered load lags the ramp by 2/ω_c = 0.159 s (8.75 kN/s): 1.39 kN
    mid = np.argmin(np.abs(F - 65e3))
    assert fbar[mid] - F[mid] == pytest.approx(8750 * 2 / (2 * np.pi * 2.0), rel=0.01, abs=0)


def test_slow_ramp_against_the_finite_difference_beam(params, ramp_run):
    """At 80 kN and 40 kN, against the FD nonlinear beam (tests/reference.py)."""
    F, w, _ = ramp_run
    law = equilibrium_of(params, "medium").law
    k1, k2, k3 = law.slopes

    def q(x):
        return law.load(x), np.where(x < law.w12, k1, np.where(x < law.w23, k2, k3))

    for load in (80e3, 40e3):
        i = np.argmin(np.abs(F - load))
        _, wfd = fd_equilibrium(q, params.EI, F[i], h=1.25e-3)
        assert w[i] == pytest.approx(wfd[0], rel=1.5e-3, abs=0), (load, w[i] / wfd[0] - 1)


@pytest.mark.parametrize("load", [36e3, 60e3])
def test_harmonic_force_about_a_fixed_load_sees_the_receptance_there(params, medium, load):
    """Multi-sine of 500 N per line about F̄: steady amplitude and phase per line against
    the analytical causal receptance at F̄, times the closed-form hold factor
    (1 - e^{-iωh})/(iωh) of a force held over each step."""
    h, T = 5e-5, 0.5
    f = np.array([50.0, 90.0, 240.0, 480.0, 700.0])
    a = 500.0
    tk = np.arange(int(round(T / h))) * h
    F = load + a * np.sin(2 * np.pi * f[:, None] * tk).sum(0)
    t, w, _ = simulate_scheduled(medium, F, h)
    sel = t > T - 0.1  # 0.1 s: whole periods of every line; transients long gone
    cols = [np.ones(sel.sum())] + [g(2 * np.pi * fi * t[sel]) for fi in f
                                   for g in (np.sin, np.cos)]
    c, *_ = np.linalg.lstsq(np.array(cols).T, w[sel], rcond=None)
    H = (c[1::2] + 1j * c[2::2]) / a
    om = 2 * np.pi * f
    ref = rail_receptance(params, "medium", f, "causal", load=load).alpha
    ref = ref * (1 - np.exp(-1j * om * h)) / (1j * om * h)
    rel = np.abs(H / ref - 1)
    assert rel.max() <= 0.005, rel
    assert c[0] == pytest.approx(equilibrium_of(params, "medium", load).w0, rel=1e-6, abs=0)


def _fixed_load_run(params, F, h):
    """Today's fixed-load model stepped with ZOH: w = w0 + C x, input F - Q."""
    doc = load_fit(params, "medium")
    ss = model_of(doc)
    Phi, Gam = zoh(ss, h)
    x = np.zeros(ss.order)
    w = np.empty(F.size)
    for k, f in enumerate(F):
        x = Phi @ x + Gam * (f - params.load)
        w[k] = doc["static_deflection"] + ss.C @ x
    return w


def test_frozen_schedule_at_the_sets_load_is_todays_model(params, medium):
    rng = np.random.default_rng(3)
    h = 1e-4
    F = params.load + 5e3 * rng.standard_normal(3000)
    _, w, fbar = simulate_scheduled(medium, F, h, load=params.load, f_filter=0.0)
    assert np.all(fbar == params.load)
    ref = _fixed_load_run(params, F, h)
    dyn = np.max(np.abs(ref - ref.mean()))
    assert np.max(np.abs(w - ref)) <= 1e-13 * dyn, np.max(np.abs(w - ref)) / dyn


def test_fast_forces_at_the_sets_load_see_todays_model(params, medium):
    """With the filter on, dynamic forces (≥ 90 Hz) barely move F̄: same response."""
    h = 5e-5
    tk = np.arange(6000) * h
    F = params.load + 5e3 * (np.sin(2 * np.pi * 90 * tk) + np.sin(2 * np.pi * 310 * tk))
    _, w, fbar = simulate_scheduled(medium, F, h, load=params.load)
    ref = _fixed_load_run(params, F, h)
    dyn = np.max(np.abs(ref - ref.mean()))
    diff = np.max(np.abs(w - ref)) / dyn
    # F̄ moves only by the start-up transient of the sines, about 5 kN · ω_c/ω
    assert np.max(np.abs(fbar - params.load)) < 0.02 * 5e3, np.max(np.abs(fbar - params.load))
    assert diff <= 2e-3, f"{diff:.2e}"


def test_bad_input_is_a_clear_error(medium):
    with pytest.raises(ParameterError, match="step size must be > 0 s"):
        ScheduledTrack(medium, 0.0, 100e3)
    with pytest.raises(ParameterError, match="static load 200000 N is outside"):
        ScheduledTrack(medium, 1e-3, 200e3)
    with pytest.raises(ParameterError, match="f_filter must be >= 0 Hz"):
        ScheduledTrack(medium, 1e-3, 100e3, f_filter=-1)
    with pytest.raises(ParameterError, match="force must be a non-empty 1-D array of finite"):
        simulate_scheduled(medium, [1e5, np.nan], 1e-3)


def test_velocity_is_the_rate_of_the_displacement(params, medium):
    """Against central differences of w: a 100 Hz force about 60 kN (h = 1e-5 s), and a
    slow ramp, where it is dw0/dF · dF/dt from the equilibrium solver."""
    h = 1e-5
    trk = ScheduledTrack(medium, h, 60e3)
    t = np.arange(4000) * h
    F = 60e3 + 2e3 * np.sin(2 * np.pi * 100 * t)
    w, v = np.empty(t.size), np.empty(t.size)
    for k, f in enumerate(F):
        w[k] = trk.step(f)
        v[k] = trk.velocity(F[k + 1] if k + 1 < F.size else f)
    fd = (w[2:] - w[:-2]) / (2 * h)
    rel = np.max(np.abs(v[1:-1] - fd)) / np.max(np.abs(fd))
    assert rel <= 2e-3, f"{rel:.2e}"
    # slow ramp at -10 kN/s from 80 kN: after 1 s the velocity is dw0/dF · rate at the
    # force held over the last step; the held staircase under a moving F̄ biases the
    # end-of-step (left-limit) velocity by O(h): measured 1.3 % at 1e-4 s, 29 % at 1e-3 s
    h = 1e-4
    trk = ScheduledTrack(medium, h, 80e3)
    rate = -10e3
    for k in range(10000):
        held = 80e3 + rate * (k + 0.5) * h
        trk.step(held)
    slope = (equilibrium_of(params, "medium", held + 1).w0
             - equilibrium_of(params, "medium", held - 1).w0) / 2
    assert trk.velocity(held) == pytest.approx(slope * rate, rel=0.025, abs=0), \
        trk.velocity(held) / (slope * rate) - 1
