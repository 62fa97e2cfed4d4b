"""Time domain through the FMU against the frequency domain; guard rails; loss of contact; CLI.

Key checks run through the PythonFMU at the host's step h = 1e-4 s; the wide sweeps (every
scheme, many steps) use the in-process model, which equals the FMU to 1e-12.
"""
import json
import math
import zipfile

import numpy as np
import pytest

from railtrack.timedomain import stepmap
from railtrack.cli import main
from railtrack.timedomain.compare import compare_random, window_band_rms
from railtrack.timedomain.cosim import InProcessTrack, TrackFMU, ensure_fmu, resolve_fmu, simulate
from railtrack.errors import ParameterError, RailtrackError
from railtrack.timedomain.excitation import Defect, harmonic_roughness, random_roughness
from railtrack.statespace.fits import load_fit, model_of
from railtrack.fmu.build import build_fmu
from railtrack.track.hertz import contact_stiffness
from railtrack.frequency.interaction import track_frfs, wheel_rail_frfs
from railtrack.frequency.roughness import psd_from_spec
from railtrack.frequency.spectra import third_octave_bands

H_HOST = 1e-4  # the host's communication step the checks are made at


@pytest.fixture(scope="module")
def fmu(tmp_path_factory, params):
    return ensure_fmu(params, build_fmu(tmp_path_factory.mktemp("fmu")))


def force_phasor(run, f0, settle, amplitude):
    """Steady contact-force response per metre of roughness ``r = a sin(ωt)``.

    Least squares of sin, cos, offset and drift; the force sits at the communication points
    (hermite) or is held over the step and belongs to mid-step (midpoint, explicit).
    """
    h = run.meta["step"]
    k = run.time[:-1] >= settle
    t = run.time[:-1][k] + (0.0 if run.meta["scheme"] == "hermite" else h / 2)
    B = np.column_stack([np.sin(2 * np.pi * f0 * t), np.cos(2 * np.pi * f0 * t),
                         np.ones_like(t), t])
    a, b, *_ = np.linalg.lstsq(B, run.contact_force[:-1][k], rcond=None)[0]
    return complex(a, b) / amplitude  # response to r = a sin(ωt): Re H sin + Im H cos


def fitted_hq(params, pad, f):
    k_H = float(contact_stiffness(params.contact_constant, params.load))
    return wheel_rail_frfs(f, model_of(load_fit(params, pad)).freqresp(f), params.wheel_mass,
                           k_H, 0.0).contact_force


def linear_model(params, pad):
    """Fitted track, wheel mass and linearised Hertz stiffness, computed here."""
    k_H = 1.5 * params.contact_constant ** (2 / 3) * params.load ** (1 / 3)
    return model_of(load_fit(params, pad)), params.wheel_mass, k_H


# --- harmonic roughness at the host's step, through the FMU ---------------------------------

def test_harmonic_roughness_at_the_host_step_reproduces_the_frf(params, fmu):
    """h = 1e-4 s, 20-630 Hz: force amplitude within 1 % of the analytical causal FRF
    (``frf --damping causal``) and the fitted model's FRF (amplitude and phase)."""
    freqs = np.array([20.0, 40.0, 63.0, 100.0, 160.0, 250.0, 400.0, 630.0])
    analytical = track_frfs(params, "medium", freqs, "causal").contact_force
    fitted = fitted_hq(params, "medium", freqs)
    err_a, err_f = [], []
    for f0 in freqs:
        track = TrackFMU(fmu, "medium")
        run = simulate(track, params, harmonic_roughness(1e-6, f0), 0.15 + max(5 / f0, 0.05),
                       H_HOST)
        track.close()
        assert run.meta["scheme"] == "hermite" and not run.meta["contact_lost"]
        H = force_phasor(run, f0, 0.15, 1e-6)
        err_a.append(abs(abs(H) / abs(analytical[list(freqs).index(f0)]) - 1))
        err_f.append(abs(H / fitted[list(freqs).index(f0)] - 1))
    err_a, err_f = np.array(err_a), np.array(err_f)
    # measured: analytical 1.3e-3 at most (the fit's own error), fitted 3.9e-5 (at 630 Hz)
    assert np.all(err_a <= 0.006), f"|H|/|H_causal| - 1 = {err_a}"
    assert np.all(err_f <= 1.9e-4), f"|H/H_fit - 1| = {err_f}"


def test_the_in_process_loop_equals_the_fmu_loop(params, fmu):
    rough = harmonic_roughness(2e-6, 170.0)
    for scheme, h in (("hermite", H_HOST), ("midpoint", 1e-5)):
        track = TrackFMU(fmu, "stiff")
        a = simulate(track, params, rough, 0.02, h, scheme)
        track.close()
        b = simulate(InProcessTrack(params, "stiff"), params, rough, 0.02, h, scheme)
        dyn = np.abs(b.contact_force - params.load).max()
        diff = np.abs(a.contact_force - b.contact_force).max() / dyn
        # measured 5.6e-13 (hermite), 4.8e-13 (midpoint)
        assert diff <= 2.5e-12, f"{scheme}: FMU vs in-process {diff:.2e} of the dynamic force"


def test_fmu_response_to_a_cubic_force_is_exact(params, fmu):
    """One step with a Taylor cubic against the FMU's own zero-order hold over n substeps of
    the force sampled at their midpoints (an independent, second-order convergent method),
    Richardson-extrapolated from n = 1000 and 2000."""
    F0, d1, d2, d3 = params.load, 3e6, -4e10, 2e15
    h = 2e-4
    a = TrackFMU(fmu, "soft")
    w_cubic, v_cubic = a.step(0.0, h, F0, d1, d2, d3)
    a.close()
    w0 = load_fit(params, "soft")["static_deflection"]
    ss = model_of(load_fit(params, "soft"))
    CB = float(ss.C @ ss.B)

    def force(t):
        return F0 + d1 * t + d2 * t ** 2 / 2 + d3 * t ** 3 / 6

    def midpoint_zoh(n):
        b = TrackFMU(fmu, "soft")
        for i in range(n):
            w, v = b.step(i * h / n, h / n, force((i + 0.5) * h / n))
        b.close()
        # the velocity's direct term belongs to the last substep's held force
        return w - w0, v + CB * (force(h) - force((n - 0.5) * h / n))

    (w1, v1), (w2, v2) = midpoint_zoh(1000), midpoint_zoh(2000)
    w_ref, v_ref = (4 * w2 - w1) / 3, (4 * v2 - v1) / 3
    ew, ev = abs((w_cubic - w0) / w_ref - 1), abs(v_cubic / v_ref - 1)
    # measured: 9e-8 before extrapolation, 9.2e-13 and 3.4e-13 after it
    assert ew <= 4e-12 and ev <= 1.5e-12, f"displacement {ew:.2e}, velocity {ev:.2e}"


# --- the step map: a second method for every scheme and step ------------------------------------

@pytest.mark.parametrize("scheme,h,f0", [
    ("hermite", 4e-4, 630.0), ("hermite", 1e-3, 155.0), ("hermite", 1e-3, 400.0),
    ("midpoint", 1e-4, 630.0), ("midpoint", 5e-5, 400.0), ("explicit", 1e-4, 400.0),
    ("explicit", 2e-5, 630.0)])
def test_simulated_error_equals_the_step_map_prediction(params, scheme, h, f0):
    """The nonlinear run (1 µm) and the linearised step map agree on the scheme's error."""
    ss, M, k_H = linear_model(params, "medium")
    predicted = stepmap.force_response(ss, M, k_H, h, scheme, [f0])[0]
    run = simulate(InProcessTrack(params, "medium"), params, harmonic_roughness(1e-6, f0),
                   0.25, h, scheme)
    H = force_phasor(run, f0, 0.15, 1e-6)
    diff = abs(H / predicted - 1)
    # measured 1.3e-7 to 1.8e-6 (the nonlinearity of 1 µm, the residual transient)
    assert diff <= 8e-6, f"{scheme} h={h} f={f0}: simulation vs step map {diff:.2e}"


def test_accuracy_targets_and_convergence_orders(params):
    """Hermite: ≤ 1 % up to 630 Hz at 1e-4 s and up to 155 Hz at 1e-3 s; orders 1, 2, 4."""
    ss, M, k_H = linear_model(params, "medium")
    f = np.geomspace(6.0, 630.0, 40)
    e4 = stepmap.step_error(ss, M, k_H, 1e-4, "hermite", f)
    e3 = stepmap.step_error(ss, M, k_H, 1e-3, "hermite", f[f <= 155.0])
    # the targets of the design (measured 3.5e-5 and 9.2e-4)
    assert e4.max() <= 0.01 and e3.max() <= 0.01, f"1e-4 s: {e4.max():.2e}, 1e-3 s: {e3.max():.2e}"
    order = {}
    for scheme in stepmap.SCHEMES:
        a, b = (stepmap.step_error(ss, M, k_H, h, scheme, [400.0])[0] for h in (4e-5, 2e-5))
        order[scheme] = math.log2(a / b)
    # measured 1.012, 2.105, 4.0008
    assert abs(order["explicit"] - 1) < 0.06, order
    assert abs(order["midpoint"] - 2) < 0.2, order
    assert abs(order["hermite"] - 4) < 0.004, order


def test_the_default_scheme_is_stable_at_every_step(params):
    """Spectral radius < 1 for every pad from 1e-6 to 1e-2 s; the explicit schemes' limits
    (measured while planning: midpoint 2.2e-4 s, explicit 3.2e-4 s) are found."""
    for pad in ("soft", "medium", "stiff"):
        model = linear_model(params, pad)
        rho = [stepmap.spectral_radius(*model, h, "hermite") for h in np.geomspace(1e-6, 1e-2, 13)]
        assert max(rho) < 1, f"{pad}: spectral radius {max(rho)}"
    model = linear_model(params, "medium")
    assert stepmap.stability_limit(*model, "hermite") is None
    assert stepmap.stability_limit(*model, "midpoint") == pytest.approx(2.2e-4, rel=0.02)
    assert stepmap.stability_limit(*model, "explicit") == pytest.approx(3.2e-4, rel=0.02)


@pytest.mark.parametrize("h", [1e-6, 1e-5, 1e-4, 1e-3, 1e-2])
def test_large_nonlinear_runs_stay_bounded_without_spurious_contact_loss(params, h):
    """Roughness that swings the force by about ±60 % of the static load (linear estimate),
    2000 steps or more at each step size: no divergence, no contact loss, the amplitude held."""
    model = linear_model(params, "medium")
    f0 = min(400.0, 0.2 / h)
    amplitude = 0.6 * params.load / abs(stepmap.force_response(*model, h, "hermite", [f0])[0])
    duration = max(2000 * h, 6 / f0)
    run = simulate(InProcessTrack(params, "medium"), params,
                   harmonic_roughness(amplitude, f0), duration, h, ramp=duration / 4)
    tail = run.contact_force[run.time >= duration / 2] / params.load
    assert not run.meta["contact_lost"] and np.all(np.isfinite(tail))
    # measured: swings between 0.40-0.44 and 1.58-1.59 of the static load
    assert 0.25 < tail.min() and tail.max() < 1.8, f"h={h}: F/Q in [{tail.min()}, {tail.max()}]"


def test_an_unstable_step_diverges_when_the_guard_is_off(params):
    """What the guard prevents: the midpoint scheme at 3e-4 s (beyond its 2.2e-4 s limit)."""
    run = simulate(InProcessTrack(params, "medium"), params, harmonic_roughness(1e-6, 100.0),
                   0.2, 3e-4, "midpoint", guard=False)
    assert run.contact_force.max() > 2 * params.load
    with pytest.raises(ParameterError, match="stable up to 0.000221 s"):
        simulate(InProcessTrack(params, "medium"), params, harmonic_roughness(1e-6, 100.0),
                 0.2, 3e-4, "midpoint")


# --- random roughness: band levels at the host's step ---------------------------------------

def test_random_roughness_band_levels_match_the_spectrum(params, fmu, capsys):
    assert main(["spectrum", "--pad", "medium", "--damping", "causal", "--speed", "160",
                 "--json"]) == 0
    fd = json.loads(capsys.readouterr().out)
    cmp = compare_random(params, "medium", speed_kmh=160, window=4.0, settle=0.5, step=H_HOST,
                         fmu_path=fmu)
    assert cmp.meta["scheme"] == "hermite" and cmp.meta["step"] == H_HOST
    centre = np.array(fd["band_centre"])
    assert np.all(np.isin(np.round(cmp.band_centre, 6), np.round(centre, 6)))
    worst = {}
    for q in ("contact_force_rms", "wheel_velocity_rms", "rail_velocity_rms"):
        ref = np.interp(cmp.band_centre, centre, fd[q])  # same exact centres
        worst[q] = float(np.abs(20 * np.log10(cmp.time_domain[q] / ref)).max())
    # measured: 0.085 dB at most
    assert max(worst.values()) <= 0.42, f"largest band difference, dB: {worst}"
    assert cmp.band_centre[0] == pytest.approx(31.62, rel=1e-3)
    assert cmp.band_centre[-1] == pytest.approx(630.96, rel=1e-4)


def test_window_band_rms_of_known_tones():
    h, n = 1e-4, 40_000
    t = np.arange(n) * h
    x = 3.0 * np.cos(2 * np.pi * 100.0 * t) + 4.0 * np.sin(2 * np.pi * 101.25 * t) + 2.0
    c, lo, hi = third_octave_bands(80, 125)
    rms = window_band_rms(x, h, lo, hi)
    assert rms[list(np.round(c)).index(100.0)] == pytest.approx(np.sqrt(9 / 2 + 16 / 2), rel=1e-9)
    assert np.sum(rms ** 2) == pytest.approx(12.5, rel=1e-9)


def test_random_roughness_has_the_psd_band_levels(params):
    psd = psd_from_spec(params.roughness)
    r = random_roughness(psd, params.speed, 4.0, 20.0, 1000.0, seed=3)
    h = 1e-5
    x = r.sample(np.arange(int(4.0 / h)) * h)
    c, lo, hi = third_octave_bands(31.5, 630)
    from railtrack.frequency.roughness import temporal_psd
    from railtrack.frequency.spectra import band_rms
    expect = band_rms(lambda om: temporal_psd(psd, om, params.speed), lo, hi)
    assert np.allclose(window_band_rms(x, h, lo, hi), expect, rtol=0.02, atol=0)
    # seeded: same seed, same series; direct sum equals the FFT path
    again = random_roughness(psd, params.speed, 4.0, 20.0, 1000.0, seed=3)
    assert np.array_equal(again.sample(np.arange(2000) * h), x[:2000])
    tt = np.array([0.1234567, 1.5, 3.25])
    direct = (r.amplitude * np.cos(2 * np.pi * r.f * tt[:, None] + r.phase)).sum(-1)
    assert np.allclose(r.sample(tt), direct, rtol=1e-9, atol=1e-15)


# --- loss of contact and impact -------------------------------------------------------------

@pytest.mark.parametrize("rough", [Defect("flat", 1.2e-3, 0.1, 160 / 3.6),
                                   Defect("dip", 2e-3, 0.3, 100 / 3.6)])
def test_loss_of_contact_and_recovery_through_the_fmu(params, fmu, rough):
    track = TrackFMU(fmu, "soft")
    run = simulate(track, params, rough, 0.25, H_HOST)
    track.close()
    assert run.meta["contact_lost"] and run.contact_lost.any()
    assert run.meta["min_contact_force"] >= 0 and np.all(np.isfinite(run.contact_force))
    last_lost = np.nonzero(run.contact_lost)[0].max()
    assert not run.contact_lost[last_lost + 1:].any()  # regained and kept
    assert run.meta["max_contact_force"] < 20 * params.load
    tail = run.contact_force[-200:]
    assert abs(tail.mean() / params.load - 1) < 0.05, tail.mean()  # settles back


@pytest.mark.parametrize("rough", [Defect("flat", 1.2e-3, 0.1, 160 / 3.6),
                                   Defect("dip", 2e-3, 0.3, 100 / 3.6)])
def test_loss_and_recontact_are_resolved_within_the_step(params, rough):
    """Event times at h = 1e-4 s against the midpoint scheme at 2e-6 s (a second method):
    within a small fraction of the step; the impact peak at 2.5e-5 s within 1 %."""
    coarse = simulate(InProcessTrack(params, "soft"), params, rough, 0.03, H_HOST)
    fine = simulate(InProcessTrack(params, "soft"), params, rough, 0.03, 2.5e-5)
    ref = simulate(InProcessTrack(params, "soft"), params, rough, 0.03, 2e-6, "midpoint")
    ev, ev_ref = coarse.meta["contact_events"], ref.meta["contact_events"]
    assert [k for _, k in ev] == [k for _, k in ev_ref] and len(ev) >= 2, (ev, ev_ref)
    lag = max(abs(a - b) for (a, _), (b, _) in zip(ev, ev_ref))
    # measured 6e-7 s (the reference's own 2e-6 s resolution): under 1 % of h
    assert lag <= 3e-6, f"event times differ by {lag:.2e} s at h = {H_HOST} s"
    peak, peak_ref = fine.meta["max_contact_force"], ref.meta["max_contact_force"]
    # measured 1.6e-5
    assert abs(peak / peak_ref - 1) <= 7e-5, f"impact peak {peak:.6g} vs {peak_ref:.6g} N"
    assert coarse.meta["min_contact_force"] == 0.0 and fine.meta["min_contact_force"] == 0.0


# --- the command line -----------------------------------------------------------------------

def test_simulate_cli_writes_csv_and_sidecar(tmp_path, capsys, fmu):
    out = tmp_path / "run.csv"
    assert main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--amplitude", "1e-6",
                 "--wavelength", "0.2", "--speed", "160", "--duration", "0.05", "--step", "1e-4",
                 "--out", str(out), "--fmu", str(fmu), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) >= {"duration", "steps", "wall_time", "max_contact_force",
                            "min_contact_force", "contact_lost"}
    assert summary["steps"] == 500 and summary["contact_lost"] is False
    assert summary["scheme"] == "hermite" and summary["step_chosen"] is False
    data = np.genfromtxt(out, delimiter=",", names=True)
    for col in ("time", "contact_force", "wheel_displacement", "rail_displacement", "roughness",
                "contact_lost"):
        assert col in data.dtype.names
    assert data.size == 501
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["frequency"] == pytest.approx(160 / 3.6 / 0.2, rel=1e-12)
    assert meta["parameter_digest"] and meta["step"] == 1e-4
    assert not list(tmp_path.glob("*.tmp"))
    # displacements are totals: static deflection at t = 0
    w0 = load_fit(load_parameters(), "medium")["static_deflection"]
    assert data["rail_displacement"][0] == pytest.approx(w0, rel=1e-12)


def load_parameters():
    from railtrack.track.parameters import load_parameters as lp
    return lp()


def test_output_interval_thins_the_csv_not_the_stepping(tmp_path, capsys):
    base = ["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "250",
            "--duration", "0.05", "--step", "1e-4", "--in-process", "--json"]
    assert main(base + ["--out", str(tmp_path / "all.csv")]) == 0
    full = json.loads(capsys.readouterr().out)
    assert main(base + ["--out", str(tmp_path / "thin.csv"), "--output-interval", "1e-3"]) == 0
    thin = json.loads(capsys.readouterr().out)
    a = np.genfromtxt(tmp_path / "all.csv", delimiter=",", names=True)
    b = np.genfromtxt(tmp_path / "thin.csv", delimiter=",", names=True)
    assert b.size == 51 and thin["rows"] == 51 and thin["steps"] == full["steps"] == 500
    for col in a.dtype.names:  # the same stepping: the rows are the full run's every tenth
        assert np.array_equal(b[col], a[col][::10]), col
    assert thin["max_contact_force"] == full["max_contact_force"]  # over every step
    code = main(base + ["--out", str(tmp_path / "bad.csv"), "--output-interval", "1.5e-4"])
    err = capsys.readouterr().err
    assert code == 2 and "--output-interval" in err and "whole number of steps" in err
    assert not (tmp_path / "bad.csv").exists()


def test_step_left_out_is_chosen_for_the_tolerance_and_holds_it(params, tmp_path, capsys):
    out = tmp_path / "auto.csv"
    assert main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "630",
                 "--duration", "0.25", "--in-process", "--out", str(out), "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["step_chosen"] is True and "chosen" in captured.err
    h = doc["step"]
    assert h in stepmap.R10_STEPS and h > H_HOST  # coarser than the host needs
    # the run at the chosen step holds 1 % against the fitted FRF, the next R10 step does not
    data = np.genfromtxt(out, delimiter=",", names=True)
    k = data["time"] >= 0.15
    t = data["time"][k]
    B = np.column_stack([np.sin(2 * np.pi * 630 * t), np.cos(2 * np.pi * 630 * t),
                         np.ones_like(t), t])
    a, b, *_ = np.linalg.lstsq(B, data["contact_force"][k], rcond=None)[0]
    err = abs(complex(a, b) / 1e-6 / fitted_hq(params, "medium", [630.0])[0] - 1)
    assert err <= 0.01, f"error at the chosen step {h}: {err:.4f}"
    nxt = stepmap.R10_STEPS[list(stepmap.R10_STEPS).index(h) + 1]
    assert stepmap.step_error(*linear_model(params, "medium"), nxt, "hermite", [630.0])[0] > 0.01


@pytest.mark.parametrize("argv,needles", [
    (["--roughness", "harmonic", "--duration", "0.1", "--step", "1e-5"], ["exactly one of"]),
    (["--roughness", "harmonic", "--frequency", "50", "--duration", "0", "--step", "1e-5"],
     ["--duration"]),
    (["--roughness", "harmonic", "--frequency", "50", "--duration", "0.1", "--step", "-1"],
     ["--step"]),
    (["--roughness", "harmonic", "--frequency", "-5", "--duration", "0.1", "--step", "1e-5"],
     ["--frequency"]),
    (["--roughness", "harmonic", "--frequency", "60000", "--duration", "0.01", "--step", "1e-5"],
     ["Nyquist frequency 50000 Hz", "--step < 8.33e-06 s"]),
    (["--roughness", "harmonic", "--frequency", "100", "--duration", "0.1", "--step", "3e-4",
      "--scheme", "midpoint"], ["unstable", "midpoint", "stable up to 0.000221 s",
                                "--scheme hermite is stable at this step"]),
    # hermite too has a limit, above the 1e-2 s the issue asks for (review: it used to
    # end in a TypeError traceback)
    (["--roughness", "harmonic", "--frequency", "1", "--duration", "1.5", "--step", "0.05"],
     ["unstable with the hermite scheme", "stable up to 0.0206 s"]),
    (["--roughness", "harmonic", "--frequency", "100", "--duration", "0.1", "--step", "5e-4",
      "--scheme", "explicit"], ["unstable", "stable up to 0.000321 s"]),
    (["--roughness", "defect", "--length", "0.01", "--duration", "0.1", "--step", "1e-3"],
     ["Nyquist"]),
    (["--roughness", "harmonic", "--frequency", "100", "--duration", "0.1", "--tolerance", "0"],
     ["--tolerance"]),
])
def test_simulate_cli_errors(tmp_path, capsys, argv, needles):
    out = tmp_path / "x.csv"
    code = main(["simulate", "--pad", "medium", "--in-process", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, err
    assert not out.exists()


def test_profile_roughness_step_chosen_for_the_model_band(params, tmp_path, capsys):
    x = np.arange(0.0, 12.0, 0.005)
    prof = tmp_path / "prof.csv"
    np.savetxt(prof, np.column_stack([x, 1e-6 * np.sin(2 * np.pi * x / 0.1)]), delimiter=",",
               header="x_m,r_m", comments="")
    base = ["simulate", "--pad", "medium", "--roughness", "profile", "--roughness-profile",
            str(prof), "--duration", "0.1", "--in-process", "--json"]
    assert main(base + ["--out", str(tmp_path / "a.csv")]) == 0
    doc = json.loads(capsys.readouterr().out)
    ss, M, k_H = linear_model(params, "medium")
    assert doc["step_chosen"] and doc["step"] == stepmap.largest_step(ss, M, k_H, "hermite",
                                                                      1000.0, f_low=20.0)
    code = main(base + ["--step", "1e-3", "--out", str(tmp_path / "b.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "Nyquist frequency 500 Hz" in err and not (tmp_path / "b.csv").exists()


# --- which FMU ------------------------------------------------------------------------------

def test_fmu_path_that_is_not_ours_is_refused_and_kept(params, tmp_path, capsys):
    fake = tmp_path / "RailTrack.fmu"
    fake.write_bytes(b"not an fmu")
    other = tmp_path / "notes.txt"
    other.write_text("keep me")
    code = main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "50",
                 "--duration", "0.01", "--step", "1e-4", "--out", str(tmp_path / "r.csv"),
                 "--fmu", str(other)])
    err = capsys.readouterr().err
    assert code == 2 and "not an FMU built by railtrack" in err and "notes.txt" in err
    assert other.read_text() == "keep me"
    with pytest.raises(ParameterError, match="not an FMU built by railtrack"):
        ensure_fmu(params, fake)
    assert fake.read_bytes() == b"not an fmu"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["RailTrack.fmu", "notes.txt"]


def test_fmu_built_for_other_parameters_is_refused(params, fmu, tmp_path):
    stale = tmp_path / "stale.fmu"
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(stale, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "resources/railtrack_fits/medium.json":
                doc = json.loads(data)
                doc["parameter_digest"] = "0" * 64
                data = json.dumps(doc).encode()
            dst.writestr(item, data)
    before = stale.read_bytes()
    with pytest.raises(ParameterError, match="built for other parameters"):
        ensure_fmu(params, stale)
    assert stale.read_bytes() == before


def test_fmu_path_that_does_not_exist_is_built_alone(params, tmp_path):
    (tmp_path / "RailTrack.fmu").write_text("someone else's file")
    target = tmp_path / "mine.fmu"
    assert ensure_fmu(params, target) == target and zipfile.is_zipfile(target)
    assert (tmp_path / "RailTrack.fmu").read_text() == "someone else's file"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["RailTrack.fmu", "mine.fmu"]


def test_native_kind_or_a_clear_error(params, monkeypatch, tmp_path):
    import railtrack.fmu.build as fmu_module
    if hasattr(fmu_module, "build_fmus"):
        path = resolve_fmu(params, "native")
        assert path.name == "RailTrackNative.fmu"
    monkeypatch.delattr(fmu_module, "build_fmus", raising=False)
    monkeypatch.setattr("railtrack.timedomain.cosim.DEFAULT_OUT", tmp_path / "no_native_here")
    with pytest.raises(RailtrackError, match="^native FMUs not available in this build$"):
        resolve_fmu(params, "native")


def test_simulate_cli_native_without_native_fmus(tmp_path, capsys, monkeypatch):
    import railtrack.fmu.build as fmu_module
    monkeypatch.delattr(fmu_module, "build_fmus", raising=False)
    monkeypatch.setattr("railtrack.timedomain.cosim.DEFAULT_OUT", tmp_path / "empty")
    out = tmp_path / "r.csv"
    code = main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "50",
                 "--duration", "0.01", "--step", "1e-4", "--out", str(out), "--fmu", "native"])
    err = capsys.readouterr().err
    assert code == 2 and err == "railtrack: error: native FMUs not available in this build\n"
    assert not out.exists()


def test_extraction_path_is_safe_for_pythonfmu(params, fmu, tmp_path, monkeypatch):
    """A temporary folder with '%' and a non-ASCII character (PythonFMU crashes the host in
    fmi2Instantiate there): the harness extracts elsewhere and runs."""
    import tempfile
    bad = tmp_path / "50%_tëmp"
    bad.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(bad))
    track = TrackFMU(fmu, "medium")
    folder = str(track._unzipped)
    w, _ = track.step(0.0, 1e-4, params.load)
    track.close()
    assert folder.isascii() and "%" not in folder and not folder.startswith(str(bad))
    assert w == pytest.approx(load_fit(params, "medium")["static_deflection"], rel=1e-12)


def test_a_refused_step_is_a_clear_error(params, fmu):
    track = TrackFMU(fmu, "medium")
    track.step(0.0, 1e-5, params.load)
    with pytest.raises(RailtrackError, match="refused the step"):
        track.step(0.0, 1e-5, params.load)  # does not start where the last step ended
    track.close()


def test_compare_cli_writes_table_and_plots(tmp_path, capsys, fmu):
    assert main(["compare", "--pad", "stiff", "--window", "1.0", "--settle", "0.3", "--step",
                 "2e-4", "--fmu", str(fmu), "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) >= {"band_centre", "time_domain", "frequency_domain_causal",
                        "frequency_domain_hysteretic", "difference_db"}
    assert doc["scheme"] == "hermite" and doc["step"] == 2e-4
    assert doc["max_abs_difference_db_31_5_630"] < 0.5, doc["max_abs_difference_db_31_5_630"]
    for name in ("compare_stiff.png", "time_series_stiff.png", "compare_stiff.json"):
        assert (tmp_path / name).exists()


def test_demo_is_the_main_job(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["max_abs_difference_db"] <= 0.5, doc["max_abs_difference_db"]
    assert doc["step"] == H_HOST and doc["scheme"] == "hermite"
    assert set(doc["seconds_per_step"]) >= {"python"}
    for kind, agreement in doc["fmu_agreement"].items():  # the native FMU, when built
        assert agreement <= 1e-9, f"{kind} vs python: {agreement:.2e}"
    report = (tmp_path / "report.md").read_text()
    assert "pass" in report and "31.5-630 Hz" in report and "us/step" in report
    for name in ("compare_medium.png", "time_series_medium.png", "pad_ratios.png",
                 "fmu/RailTrack.fmu"):
        assert (tmp_path / name).exists()


def test_fmu_path_to_an_fmi3_fmu_is_a_clear_error(params, tmp_path, capsys):
    # review: an FMI 3.0 FMU of ours was opened as FMI 2.0 and ended in fmpy's traceback
    from railtrack.fmu.build import build_fmus
    path = build_fmus(tmp_path, params.source, kinds=("native3",))["native3"]
    before = path.read_bytes()
    code = main(["simulate", "--pad", "medium", "--roughness", "harmonic", "--frequency", "100",
                 "--duration", "0.01", "--step", "1e-4", "--fmu", str(path),
                 "--out", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert "FMI 3.0 FMU" in err and "FMI 2.0 co-simulation" in err, err
    assert path.read_bytes() == before and not (tmp_path / "r.csv").exists()
