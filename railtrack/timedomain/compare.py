"""Time domain against frequency domain: 1/3-octave band rms of a random-roughness run.

The random roughness is periodic over the analysis window (:func:`random_roughness`),
so the FFT of exactly one window after the transient has every component on a bin;
band rms is the root of the summed bin mean squares. The frequency-domain reference is
:func:`railtrack.frequency.spectra.band_spectra` with causal damping (the law the FMU's fit
carries), the hysteretic result shown beside it.
"""
import math
from dataclasses import dataclass

import numpy as np

from .cosim import check_step, open_track_fmu, resolve_fmu, served_load, simulate
from ..track.equilibrium import equilibrium_of
from ..errors import ParameterError, positive, require
from .excitation import random_roughness
from ..frequency.roughness import psd_from_spec
from ..frequency.spectra import (QUANTITIES, band_levels, band_ratio_db, band_spectra, nominal_band,
                      third_octave_bands)
from ..units import resolve_speed

__all__ = ["window_band_rms", "Comparison", "compare_random", "compare_random_wheels"]


def _series(quantity):
    """Run time series of a band quantity: ``contact_force_rms`` → ``contact_force``."""
    return quantity.removesuffix("_rms")


def window_band_rms(x, h, lower, upper):
    """Band rms of samples ``x`` (step ``h``) in bands ``[lower, upper)`` Hz, by FFT."""
    x = np.asarray(x, dtype=float)
    n = x.size
    X = np.fft.rfft(x - x.mean())
    ms = 2 * np.abs(X) ** 2 / n ** 2  # mean square of each bin's cosine
    f = np.fft.rfftfreq(n, h)
    return np.array([np.sqrt(ms[(f >= lo) & (f < hi)].sum()) for lo, hi in zip(lower, upper)])


@dataclass
class Comparison:
    """Band table of a random-roughness run and its frequency-domain references."""

    band_centre: np.ndarray
    time_domain: dict
    causal: dict
    hysteretic: dict
    run: object
    meta: dict

    def difference_db(self, quantity):
        """Time domain − causal frequency domain, dB."""
        return band_ratio_db(self.time_domain[quantity], self.causal[quantity])

    def max_abs_db(self, f_lo=31.5, f_hi=630.0):
        sel = (self.band_centre > f_lo * 0.95) & (self.band_centre < f_hi * 1.05)
        return max(float(np.abs(self.difference_db(q)[sel]).max()) for q in QUANTITIES)

    def table(self):
        head = (f"{'band Hz':>8s} | {'contact force N':^36s} | {'wheel vibration velocity m/s':^36s} | "
                f"{'rail vibration velocity m/s':^36s}")
        sub = f"{'':8s} | " + " | ".join([f"{'time':>9s} {'causal':>9s} {'dB':>6s} {'hyst':>9s}"] * 3)
        rows = [head, sub]
        for i, c in enumerate(self.band_centre):
            cells = []
            for q in QUANTITIES:
                cells.append(f"{self.time_domain[q][i]:9.3e} {self.causal[q][i]:9.3e} "
                             f"{self.difference_db(q)[i]:6.2f} {self.hysteretic[q][i]:9.3e}")
            rows.append(f"{nominal_band(c):8g} | " + " | ".join(cells))  # IEC nominal label
        return "\n".join(rows)

    def to_dict(self):
        """JSON-ready table: rms per band (m/s, N) and levels in dB (docs/model.md (10.1))."""
        domains = {"time_domain": self.time_domain, "frequency_domain_causal": self.causal,
                   "frequency_domain_hysteretic": self.hysteretic}
        return {"band_centre": self.band_centre.tolist(),
                "band_nominal": nominal_band(self.band_centre).tolist(),
                "levels": {k: {q: v.tolist() for q, v in band_levels(d).items()}
                           for k, d in domains.items()},
                "time_domain": {q: v.tolist() for q, v in self.time_domain.items()},
                "frequency_domain_causal": {q: v.tolist() for q, v in self.causal.items()},
                "frequency_domain_hysteretic": {q: v.tolist() for q, v in self.hysteretic.items()},
                "difference_db": {q: self.difference_db(q).tolist() for q in QUANTITIES},
                "max_abs_difference_db_31_5_630": self.max_abs_db(), **self.meta}


SLOW = 5.0  # Hz: under a load profile, the slow part removed before the bands (28 Hz on)


def _dynamic(x, h, profile):
    """The series ``x`` (step ``h``) for the bands: as it is, or under a load profile less its
    slow part (:func:`~railtrack.timedomain.loadprofile.zero_phase_low_pass` at
    :data:`SLOW` Hz, 1e-3 of the power at 28 Hz): the quasi-static response to the profile
    is no periodic signal and would leak into every band through the window's ends."""
    if profile is None:
        return x
    from .loadprofile import zero_phase_low_pass
    return x - zero_phase_low_pass(x, h, SLOW)


def _random_run(params, speed, window, settle, seed, psd, step, check, chosen=None):
    """The random roughness and step of a comparison, checked before any FMU work.

    ``check(roughness, step)`` is the coupling's guard (``step=None``: it chooses one and
    returns ``(step, info)``); a chosen step is reduced to divide ``window`` and reported
    through ``chosen(step)``. Returns ``(window, settle, roughness, step)``.
    """
    window, settle = positive("--window", window, "s"), positive("--settle", settle, "s")
    psd = psd_from_spec(params.roughness) if psd is None else psd
    rough = random_roughness(psd, speed, window, 20.0, 1000.0, seed)
    if step is None:
        step = check(rough, None)[0]
        step = window / math.ceil(window / step - 1e-9)
        if chosen:
            chosen(step)
    step = positive("--step", step, "s")
    require(abs(window / step - round(window / step)) < 1e-6,
            f"--window ({window} s) must be a whole number of --step ({step} s)")
    check(rough, step)
    return window, settle, rough, step


def compare_random(params, pad="medium", speed=None, window=4.0, settle=0.5, step=1e-4,
                   seed=0, fmu_path=None, progress=None, track=None, scheme="hermite",
                   tolerance=0.01, log=None, *, speed_kmh=None, speed_ms=None, psd=None,
                   load=None, load_filter_frequency=None, profile=None):
    """Random-roughness run through the FMU and its band comparison (bands 31.5–630 Hz).

    ``speed_kmh`` (km/h) or ``speed_ms`` (m/s): running speed (default: the parameter
    set's; a bare ``speed`` is refused as ambiguous). ``window``, ``settle``, ``step`` in
    s. ``fmu_path``: ``python`` (default), ``native`` or the path of an FMU
    (:func:`~railtrack.timedomain.cosim.resolve_fmu`); ``track`` may replace the FMU (an
    :class:`~railtrack.timedomain.cosim.InProcessTrack`). ``step=None``: the largest step that holds
    ``tolerance`` up to the roughness' top frequency (1000 Hz), reduced to divide ``window``.
    ``psd`` is the wavenumber roughness PSD of both domains (default: the parameter set's).
    ``load`` (N): static wheel load of both domains (default: the parameter set's): the
    FMU's ``static_load``, the wheel's weight and the equilibrium the frequency domain is
    linearised at; outside the served range an error before anything is built.
    ``load_filter_frequency`` (Hz): the FMU's load-following model (> 0), compared with the
    frequency domain at ``load`` (its filter passes 0.2 % of the dynamic force at 44 Hz).
    ``profile`` (:class:`~railtrack.timedomain.loadprofile.LoadProfile`, one wheel; not with
    ``load``): the static wheel load follows it (the FMU starts at its first load); the
    frequency domain is at its time-weighted mean over the analysed window, each series is
    less its slow part (below 5 Hz) before the bands, and ``meta["static_curve"]`` compares the rail
    level with the equilibrium at the filtered load
    (:func:`~railtrack.timedomain.loadprofile.static_curve_deviation`).
    """
    speed = resolve_speed(params.speed, speed_kmh, speed_ms, speed, "compare_random")
    if profile is not None:
        require(load is None, "compare_random: with a load profile the load is the profile's")
        require(profile.n_wheels == 1, f"--load-profile with {profile.n_wheels} load columns: "
                "this comparison has one wheel (time,load)")
        for F in (profile.load.min(), profile.load.max()):
            try:
                served_load(params, pad, float(F))
            except ParameterError as exc:
                raise ParameterError(f"--load-profile {profile.source}: a load of the profile"
                                     f"{str(exc).removeprefix('--load')}") from None
        load = float(profile.load[0, 0])
    load = served_load(params, pad, load)
    window, settle, rough, step = _random_run(
        params, speed, window, settle, seed, psd, step,
        lambda r, h: check_step(params, pad, r, h, scheme, tolerance, load),
        log and (lambda h: log(f"--step {h:g} s chosen (--tolerance {tolerance:g} at 1000 Hz, "
                               f"{scheme} scheme)")))
    own = track is None
    if own:
        track = open_track_fmu(params, lambda: resolve_fmu(params, fmu_path, log), pad,
                               static_load=None if load == params.load else load,
                               load_filter_frequency=load_filter_frequency)
    try:
        # fade in (well inside the discarded transient) so the run starts without an impact
        if profile is None:
            run = simulate(track, params, rough, settle + window, step, scheme,
                           progress=progress, ramp=0.1 * settle, tolerance=tolerance, load=load)
        else:
            from .loadprofile import simulate_with_profile
            run = simulate_with_profile(track, params, rough, profile, settle + window, step,
                                        ramp=0.1 * settle, scheme=scheme, progress=progress,
                                        tolerance=tolerance)
    finally:
        if own:
            track.close()
    centre, lower, upper = third_octave_bands(31.5, 630.0)
    k0 = int(round(settle / step))
    n = int(round(window / step))
    td = {q: window_band_rms(_dynamic(getattr(run, _series(q)), step, profile)[k0:k0 + n],
                             step, lower, upper)
          for q in QUANTITIES}
    start_load = load
    if profile is not None:  # the frequency domain at the mean load of the analysed window
        load = served_load(params, pad, profile.mean(settle + window, start=settle))
    eq = equilibrium_of(params, pad, load)
    fd = {law: band_spectra(params, pad, law, None, 31.5, 630.0, equilibrium=eq, speed_ms=speed,
                            psd=psd)
          for law in ("causal", "hysteretic")}
    meta = {"pad": pad, "speed": speed, "window": window, "settle": settle, "step": step,
            "scheme": scheme, "seed": seed, "harmonics": int(rough.f.size),
            "wall_time": run.wall_time, "load": load,
            "fmu": str(track.path) if hasattr(track, "path") else None,
            "fmu_parameter_digest": getattr(track, "parameter_digest", None),
            "contact_lost": bool(run.meta["contact_lost"])}
    if profile is not None:
        from .loadprofile import static_curve_deviation
        meta["load_profile"] = {**run.meta["load_profile"], "load_start": start_load,
                                "mean_load": load, "mean_over": [settle, settle + window],
                                "note": "static wheel load Q(t) of the profile (linear "
                                        "between rows); the FMU's static_load is its start "
                                        "value, the frequency domain is at its time-weighted "
                                        "mean over the analysed window (key load); every "
                                        "series less its slow part (zero-phase low-pass at "
                                        f"{SLOW:g} Hz) before the bands"}
        meta["load_filter_frequency"] = float(load_filter_frequency or 0.0)
        meta["static_curve"] = static_curve_deviation(run, params, pad,
                                                      load_filter_frequency, settle)
    return Comparison(centre, td, {q: getattr(fd["causal"], q) for q in QUANTITIES},
                      {q: getattr(fd["hysteretic"], q) for q in QUANTITIES}, run, meta)



def compare_random_wheels(params, positions, pad="medium", window=4.0, settle=0.5, step=1e-4,
                          seed=0, fmu_path=None, progress=None, tolerance=0.01, log=None, *,
                          speed_ms=None, psd=None, profile=None, load_filter_frequency=None,
                          open_track=None):
    """:func:`compare_random` for N wheels on the multi-port FMU: per-wheel band rms of the
    time domain (:func:`railtrack.timedomain.cosim_wheels.simulate_wheels`) against the coupled N×N
    frequency domain (:func:`railtrack.frequency.bogie.bogie_band_spectra`, causal damping; the
    hysteretic result beside it). Returns ``(band_centre, {"time_domain", "causal",
    "hysteretic"}: {quantity: (N, nb)}, run, meta)``.

    ``profile`` (:class:`~railtrack.timedomain.loadprofile.LoadProfile`, N load columns):
    each wheel's static load follows its column
    (:func:`~railtrack.timedomain.loadprofile.simulate_wheels_with_profile`; the FMU starts
    at the first row, ``static_load[j]``) and the FMU runs ``load_filter_frequency`` (Hz).
    The frequency domain is the bogie's at one common load, the mean over the wheels of each
    wheel's time-weighted mean over the analysed window (``meta["load"]``; per-wheel
    differences are not in it); every series is less its slow part (below 5 Hz) before the
    bands, and ``meta["static_curve"]`` compares each wheel's rail level with the
    equilibrium under all the wheels' loads along the profile
    (:func:`~railtrack.timedomain.loadprofile.static_curve_deviation_wheels`).
    ``open_track()``: opens the track FMU instead of the default (the command line's, which
    names its options when the FMU refuses the start loads); called after the checks.
    """
    from ..frequency.bogie import bogie_band_spectra
    from .cosim_wheels import check_step_wheels, resolve_bogie_fmu, simulate_wheels
    from ..frequency.multiwheel import bogie_equilibrium_of
    speed = resolve_speed(params.speed, None, speed_ms, where="compare_random_wheels")
    N = len(positions)
    if profile is not None:
        require(profile.n_wheels == N, f"--load-profile with {profile.n_wheels} load columns: "
                f"this comparison has {N} wheels")
    window, settle, rough, step = _random_run(
        params, speed, window, settle, seed, psd, step,
        lambda r, h: check_step_wheels(params, positions, r, h, speed, tolerance))
    if open_track is None:
        def open_track():
            return open_track_fmu(
                params, lambda: resolve_bogie_fmu(params, positions, fmu_path, log), pad,
                static_load=None if profile is None else float(np.mean(profile.load[0])),
                load_filter_frequency=load_filter_frequency or None,
                wheel_loads=None if profile is None else profile.load[0])
    load = None
    if profile is not None:  # one common load: the wheels' mean of their window means
        means = [profile.mean(settle + window, j, start=settle) for j in range(N)]
        load = float(np.mean(means))
    eq = bogie_equilibrium_of(params, pad, positions, load)  # refused before the run
    track = open_track()
    try:
        if profile is None:
            run = simulate_wheels(track, params, rough, settle + window, step, speed,
                                  progress, ramp=0.1 * settle, tolerance=tolerance)
        else:
            from .loadprofile import simulate_wheels_with_profile
            run = simulate_wheels_with_profile(track, params, rough, profile, settle + window,
                                               step, speed, ramp=0.1 * settle,
                                               progress=progress, tolerance=tolerance)
    finally:
        track.close()
    centre, lower, upper = third_octave_bands(31.5, 630.0)
    k0, n = int(round(settle / step)), int(round(window / step))
    # the slow part is taken of the window alone: the filter's ends (odd reflection) then
    # meet at both ends of the window, which keeps its periodic continuation continuous
    # (of the whole run, one end follows the run's last value: measured up to 11 dB at
    # 630 Hz in a wheel's velocity; 2 dB with the run longer than the window)
    out = {"time_domain": {q: np.stack([window_band_rms(
        _dynamic(getattr(run, _series(q))[k0:k0 + n, j], step, profile), step, lower,
        upper) for j in range(N)]) for q in QUANTITIES}}
    for law in ("causal", "hysteretic"):
        fd = bogie_band_spectra(params, pad, positions, law, 31.5, 630.0, equilibrium=eq,
                                psd=psd, speed_ms=speed)
        out[law] = {q: getattr(fd, q) for q in QUANTITIES}
    meta = {"pad": pad, "speed": speed, "window": window, "settle": settle, "step": step,
            "scheme": "hermite", "seed": seed, "harmonics": int(rough.f.size),
            "wall_time": run.wall_time, "positions": [float(x) for x in positions],
            "n_wheels": N}
    if load_filter_frequency or profile is not None:  # the options' keys
        meta["load_filter_frequency"] = float(load_filter_frequency or 0.0)
    if profile is not None:
        from .loadprofile import static_curve_deviation_wheels
        meta["load"] = load
        meta["load_profile"] = {
            **run.meta["load_profile"], "mean_load": means, "mean_over": [settle,
                                                                          settle + window],
            "frequency_domain_load": load,
            "note": "static load Q_j(t) of wheel j (lists: wheel 1 first; linear between "
                    "rows); the FMU's static_load[j] is its start value; the frequency "
                    "domain is the bogie's at one common load (key load): the mean over the "
                    "wheels of each wheel's time-weighted mean over the analysed window "
                    "(mean_load) - the wheels' differences in load are not in the "
                    "frequency domain; every series less its slow part (zero-phase "
                    f"low-pass at {SLOW:g} Hz) before the bands"}
        meta["wheel_static_loads"] = run.meta["wheel_static_loads"]
        meta["contact_lost"] = bool(run.meta["contact_lost"])
        try:
            meta["static_curve"] = static_curve_deviation_wheels(run, params, pad,
                                                                 load_filter_frequency, settle)
        except ParameterError as exc:  # a quasi-static load beyond the equilibrium's range
            meta["static_curve"] = {"max_relative_deviation": None, "wheels": None,
                                    "note": f"not computed: {exc}"}
    return centre, out, run, meta
