"""A wheel rolling over the sleepers through the bay FMU (issue 20, item 2): the harness's
run on a smooth rail against a direct integration of the same continuous equations, the
sleeper-passing line and its harmonics, and the guard rails (passing harmonics against
Nyquist and the step's useful band, Floquet stability of the coupled step map against the
continuous loop's monodromy)."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import bayref
from railtrack.errors import ParameterError
from railtrack.fmu.bay import build_bay_native, quasi_static_table
from railtrack.resources import FMU_SRC
from railtrack.statespace.bayfits import fit_bay
from railtrack.statespace.bayscheduled import floquet_multipliers
from railtrack.timedomain.rolling import (NoRoughness, RollingTrackFMU,
                                          floquet_step_multipliers, rolling_step,
                                          simulate_rolling)
from railtrack.track.hertz import contact_stiffness
from railtrack.track.parameters import load_parameters

V160 = 160 / 3.6


@pytest.fixture(scope="module")
def params():
    return load_parameters(None)


@pytest.fixture(scope="module")
def fits():
    return fit_bay(bayref.family(), n_samples=250)[0]


@pytest.fixture(scope="module")
def fmu(fits, params, tmp_path_factory):
    doc = {**fits.to_dict(), "pad": "medium", "beam": "euler-bernoulli",
           "static_load": params.load, "damping": "closed-form test family",
           "check": {"fit_band": [1.0, 5000.0]},
           "moving_static_load": quasi_static_table()}  # the family is no track to move on
    return build_bay_native(tmp_path_factory.mktemp("rolling"), [doc], FMU_SRC, "2.0")


def _direct(fits, params, speed, t_end, t_eval):
    """The continuous rolling-wheel equations integrated directly (DOP853):
    q' = A q + B (F − Q), M u'' = Q − F, F = C_c max(δ0 + Δu − (w − w0(0)), 0)^{3/2},
    w = w0(ξ) + C(ξ) q, ξ = V t/d mod 1; the contact force at ``t_eval``."""
    Q, M, Cc = params.load, params.wheel_mass, params.contact_constant
    d0 = (Q / Cc) ** (2 / 3)
    w_ref = fits.static_deflection(0.0)
    n = fits.order

    def force(t, z):
        xi = (speed * t / fits.bay) % 1.0
        w = fits.static_deflection(xi) + fits.output_row(xi) @ z[:n]
        d = d0 + z[n] - (w - w_ref)
        return Cc * d ** 1.5 if d > 0 else 0.0

    def rhs(t, z):
        F = force(t, z)
        return np.concatenate([fits.A @ z[:n] + fits.B * (F - Q), [z[n + 1], (Q - F) / M]])

    sol = solve_ivp(rhs, (0, t_end), np.zeros(n + 2), method="DOP853", rtol=1e-10,
                    atol=1e-16, t_eval=t_eval, max_step=2e-5)
    return np.array([force(t, z) for t, z in zip(sol.t, sol.y.T)])


def _lines(F, h, f0, k_max=3):
    """Amplitudes (N) of the harmonics k f0 of ``F`` (a whole number of periods)."""
    X = np.fft.rfft(F - F.mean()) * 2 / F.size
    f = np.fft.rfftfreq(F.size, h)
    return np.array([abs(X[np.argmin(abs(f - k * f0))]) for k in range(1, k_max + 1)])


def test_smooth_rail_passing_lines_against_a_direct_integration(fits, params, fmu):
    V = V160
    h, info = rolling_step(fits, params, V)
    assert h == 1e-4 and info["passing_harmonics_resolved"] >= 30
    settle, n_bays = 0.2, 20
    period = fits.bay / V
    m = int(round(n_bays * period / h))
    duration = settle + m * h
    trk = RollingTrackFMU(fmu, "medium", V)
    try:
        run = simulate_rolling(trk, params, fits, NoRoughness(), duration, V, h)
    finally:
        trk.close()
    assert not run.meta["contact_lost"]
    assert "delta(xi; V)" in run.meta["static_load_model"]  # the output names its model
    F = run.contact_force[-m:]
    t = run.time[-m:]
    ref = _direct(fits, params, V, run.time[-1], t)
    f_pass = V / fits.bay
    # a whole number of bays in the window (m h = 20 d/V to 1e-4 s): lines on FFT bins
    assert abs(m * h * f_pass - n_bays) < 0.01
    got, want = _lines(F, h, f_pass), _lines(ref, h, f_pass)
    assert want.min() > 100  # the parametric excitation is there: N, not round-off
    assert np.abs(got / want - 1).max() < 1e-3, (got, want)  # measured 1.2e-4
    err = np.abs(F - ref).max() / np.abs(ref - params.load).max()
    assert err < 1e-3, err


def test_the_readme_figures_lines_against_a_direct_integration(fits, params, fmu):
    """``railtrack figures --rolling``'s numbers (``plots_rolling.passing_lines``: its step,
    window and FFT) on the closed-form fits at 160 km/h against the direct integration's
    lines over the same window. Measured: 8.1e-5, 1.2e-5, 1.2e-4 at V/d, 2V/d, 3V/d (the
    step 1e-4 s, 135 per bay). Mutation caught: the lines read one FFT bin low."""
    pytest.importorskip("matplotlib")
    from railtrack.plots_rolling import N_ANALYSE, N_SETTLE, passing_lines
    r = passing_lines(params, fits, "medium", V160, fmu)
    h, spb = r["step"], r["steps_per_bay"]
    period = fits.bay / V160
    assert abs(spb * h - period) < 1e-12 * period
    assert r["frequency"][0] == pytest.approx(1 / period, rel=1e-12)
    t = (N_SETTLE * spb + np.arange(N_ANALYSE * spb)) * h
    ref = _direct(fits, params, V160, t[-1], t)
    want = _lines(ref, h, 1 / period)
    got = np.array(r["amplitude"][:3])
    assert want.min() > 100
    assert np.abs(got / want - 1).max() < 4e-4, (got, want)  # measured 8.1e-5 … 1.2e-4
    from pathlib import Path
    from railtrack.outputs import is_railtrack_png
    png = Path(__file__).resolve().parents[1] / "docs" / "rolling_smooth.png"
    assert is_railtrack_png(png) and png.stat().st_size < 200_000  # the README's copy


def test_no_line_without_sleepers(fits, params, fmu):
    """The same run on a track whose bay fits do not vary along the bay (every knot the
    mid-span one): a constant force, no passing lines (the excitation is the bay's)."""
    from railtrack.statespace.bayfits import BayFits
    from railtrack.fmu.bay import build_bay_native as build
    j = fits.n_knots - 1
    flat = BayFits(fits.bay, fits.A, fits.B, np.tile(fits.C[j], (fits.n_knots, 1)),
                   np.full(fits.n_knots, fits.w0[j]), fits.u, fits.pinned_pinned_frequency)
    doc = {**flat.to_dict(), "pad": "medium", "beam": "euler-bernoulli",
           "static_load": params.load, "check": {"fit_band": [1.0, 5000.0]},
           "moving_static_load": quasi_static_table()}
    import tempfile
    path = build(tempfile.mkdtemp(), [doc], FMU_SRC, "2.0")
    trk = RollingTrackFMU(path, "medium", V160)
    try:
        run = simulate_rolling(trk, params, flat, NoRoughness(), 0.1, V160, 1e-4)
    finally:
        trk.close()
    assert np.abs(run.contact_force - params.load).max() < 1e-6 * params.load


def test_floquet_of_the_step_map_is_the_continuous_loop_at_small_steps(fits, params):
    """The discrete Floquet multipliers (product of the hermite step maps over a bay) at a
    small step against the continuous loop's monodromy (d20's expm product), the largest
    ones; and the frozen-track limit: a position-independent track gives exp(λ d/V)."""
    V = 30.0
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    h = fits.bay / V / 600
    mu_d = floquet_step_multipliers(fits, params.wheel_mass, k_H, V, h, "hermite")
    mu_c = floquet_multipliers(fits, params.wheel_mass, k_H, V, substeps=600)
    top_d = np.sort(np.abs(mu_d))[::-1][:6]
    top_c = np.sort(np.abs(mu_c))[::-1][:6]
    assert np.abs(top_d / top_c - 1).max() < 1e-4, (top_d, top_c)  # measured 7e-6


@pytest.mark.parametrize("kmh", [20, 80, 160, 230, 300])
def test_stable_at_the_chosen_step_up_to_300_kmh(fits, params, kmh):
    h, info = rolling_step(fits, params, kmh / 3.6)
    assert info["floquet_max"] < 1 and info["spectral_radius"] < 1


def test_passing_frequency_at_or_above_nyquist_is_refused(fits, params):
    V = 83.0  # m/s: V/d = 138 Hz
    with pytest.raises(ParameterError, match="sleeper-passing frequency .* Nyquist"):
        rolling_step(fits, params, V, step=4e-3, scheme="hermite")


def test_a_step_too_coarse_for_the_first_harmonic_warns(fits, params):
    """83 m/s (V/d = 138 Hz) at 2.5e-3 s: below Nyquist (200 Hz), stable, but the step holds
    1 % only up to 110 Hz: not one passing harmonic resolved."""
    with pytest.warns(UserWarning, match="below the sleeper-passing frequency"):
        h, info = rolling_step(fits, params, 83.0, step=2.5e-3, scheme="hermite")
    assert info["passing_harmonics_resolved"] == 0 and info["useful_band"] < 138


def test_an_unstable_step_is_refused_with_the_floquet_multiplier(fits, params):
    with pytest.raises(ParameterError, match="Floquet"):
        rolling_step(fits, params, V160, step=1e-3, scheme="explicit")


@pytest.mark.parametrize("beam", ["euler-bernoulli", "timoshenko"])
def test_stored_fits_roll_stably_at_the_chosen_step_up_to_300_kmh(params, beam):
    """The parameter set's bay fits (medium pad): the chosen step's Floquet multipliers over
    a bay inside the unit circle from 20 to 300 km/h (measured at most 0.981 EB, 0.995
    Timoshenko: lightly damped modes over a bay of 7 ms), and at 80 km/h the discrete
    multipliers are the continuous loop's."""
    from railtrack.errors import StaleFitError
    from railtrack.statespace.bayfiles import bay_fits_of, read_bay_fits
    try:
        fits = bay_fits_of(read_bay_fits(params, "medium", beam))
    except StaleFitError as exc:
        pytest.skip(str(exc))
    for kmh in (20, 120, 230, 300):
        h, info = rolling_step(fits, params, kmh / 3.6)
        assert info["floquet_max"] < 1, kmh
    V = 80 / 3.6
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    h = fits.bay / V / 400
    top_d = np.sort(np.abs(floquet_step_multipliers(fits, params.wheel_mass, k_H, V, h,
                                                    "hermite")))[::-1][:4]
    top_c = np.sort(np.abs(floquet_multipliers(fits, params.wheel_mass, k_H, V,
                                               substeps=400)))[::-1][:4]
    assert np.abs(top_d / top_c - 1).max() < 3e-4, (top_d, top_c)  # measured 3.5e-5 EB
