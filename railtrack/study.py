"""Rail-pad variability study: Monte Carlo over the manufacturing tolerance band, on Dask.

Sampling model. A manufactured pad lies between the soft and stiff limit curves:
``u(Q) = u_soft + θ(Q) (u_stiff - u_soft)`` with ``θ`` drifting smoothly from ``t_lo``
at no load to ``t_hi`` at high load (:class:`~railtrack.track.characteristics.MixedPad`), so
the elastic and the rigid part of the pad vary independently. For a band narrowed to a
fraction ``width`` of its full width about the medium pad,
``t = 1/2 + width (U - 1/2)`` with ``U`` uniform on [0, 1], one ``U`` for each of
``t_lo`` and ``t_hi``, drawn from ``numpy.random.default_rng([seed, i])``: sample ``i``
depends only on the seed and ``i``. ``t_lo = t_hi = 0, 1/2, 1`` are the paper's soft,
medium and stiff pads.

Each sample: bilinear fit, equilibrium, receptance, FRFs and 1/3-octave band spectra
(frequency domain; damping law selectable). Table columns: ``{quantity}_rms_{centre}``
(m/s, N; exact band centre to 0.1 Hz) and ``{quantity}_level_{nominal}`` (dB re 1e-9 m/s
or 1e-6 N, docs/model.md (10.1); nominal IEC band label). Rows are appended to a CSV file
as samples finish (flushed, so an interruption keeps every finished row), each with a
checksum of its values and the settings; a rerun with the same output reuses only the rows
it can check (:func:`load_results`), rewrites the table without the others and computes
what is missing. The settings live beside the table in ``OUT.meta.json``.

Wheel load (``load_range=(LO, HI)``, ``study --load-range LO HI``): the static wheel load
is one more sampled variable, ``F = LO + (HI - LO) U₃`` with ``U₃`` the third uniform of
the same generator (so ``t_lo``, ``t_hi`` are the ones drawn without a load range), in a
column ``load`` (N) after ``t_hi``; each sample is linearised at the equilibrium under its
own load (track and Hertz contact). Every sampled pad must stay within its applicability
limit at ``HI``: a screen of the band (:func:`check_load_range`) refuses an ``HI`` beyond
it before any work, and each sample checks its own pad at ``HI`` (a pad between the
screen's points that fails stops the study with the sample named; the rows finished stay).
Without a load range the table, its checksums and :func:`results_digest` are unchanged.
"""
import dataclasses
import hashlib
import json
from dataclasses import InitVar, dataclass
from pathlib import Path

import numpy as np

from .track.characteristics import MixedPad
from .track.equilibrium import solve_equilibrium
from .errors import ParameterError, RailtrackError, integer, require
from .outputs import MARKER, check_file, is_marked_json, marked, write_atomic, write_json
from .frequency.roughness import psd_from_spec
from .frequency.spectra import (QUANTITIES, band_levels, band_spectra, level_name, nominal_band,
                      third_octave_bands)
from .units import resolve_speed

__all__ = ["QUANTITIES", "MAX_SAMPLES", "MAX_WORKERS", "columns", "draw", "evaluate",
           "StudySettings", "StudyRun", "check_outputs", "check_workers", "check_load_range",
           "run_study", "load_results", "results_digest", "summarise"]

FEATURES = ("t_lo", "t_hi", "k_elastic", "k_rigid", "w0", "l1", "l2")
BANDS = third_octave_bands(10.0, 1000.0)[0]
NOMINAL = nominal_band(BANDS)


@dataclass(frozen=True)
class StudySettings:
    """What a study's rows depend on; stored beside the output and checked on resume.

    The running speed is given as ``speed_ms`` (m/s) or ``speed_kmh`` (km/h, converted);
    ``None``: the parameter set's. A bare ``speed=`` is refused as ambiguous.
    """

    seed: int = 0
    width: float = 1.0
    damping: str = "hysteretic"
    speed_ms: float = None
    """Running speed, m/s; None: the parameter set's."""
    parameter_digest: str = ""
    roughness: dict = None
    """Roughness PSD table (``{model = ..., ...}``, :func:`psd_from_spec`); None: the
    parameter set's."""
    load_range: tuple = None
    """``(LO, HI)``: static wheel load drawn uniformly in [LO, HI], N, ``0 < LO <= HI``
    (``LO = HI``: one fixed load); None: the parameter set's load, not sampled."""
    speed_kmh: InitVar[float] = None
    speed: InitVar[float] = None

    def __post_init__(self, speed_kmh, speed):
        require(np.isfinite(self.width) and 0 < self.width <= 1,
                f"--width must be in (0, 1], got {self.width!r}")
        if self.load_range is not None:
            try:
                lo, hi = (float(x) for x in self.load_range)
            except (TypeError, ValueError):
                raise ParameterError("--load-range takes two loads LO HI in N, got "
                                     f"{self.load_range!r}") from None
            require(np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi,
                    f"--load-range LO HI must be finite loads with 0 < LO <= HI (N), got "
                    f"{lo!r} {hi!r}")
            object.__setattr__(self, "load_range", (lo, hi))
        object.__setattr__(self, "speed_ms", resolve_speed(None, speed_kmh, self.speed_ms,
                                                           speed, "StudySettings"))

    def to_dict(self):
        # "speed" (m/s) is the key of the settings files written before speed_ms
        d = {"seed": self.seed, "width": self.width, "damping": self.damping,
             "speed": self.speed_ms, "parameter_digest": self.parameter_digest}
        if self.roughness is not None:  # absent for the default: older tables still resume
            d["roughness"] = self.roughness
        if self.load_range is not None:  # likewise
            d["load_range"] = list(self.load_range)
        return d


def draw(settings, i):
    """Sampled variables of sample ``i``: band positions ``(t_lo, t_hi)``, and with a
    load range the static wheel load (N) as a third element."""
    u = np.random.default_rng([settings.seed, i]).uniform(size=2)
    t = tuple(float(0.5 + settings.width * (x - 0.5)) for x in u)
    if settings.load_range is None:
        return t
    lo, hi = settings.load_range
    u3 = np.random.default_rng([settings.seed, i]).uniform(size=3)[2]  # same stream, 3rd draw
    return (*t, float(lo + (hi - lo) * u3))


def columns(load=False):
    """Column names of the results table (``load=True``: with the sampled ``load``, N)."""
    features = (*FEATURES[:2], "load", *FEATURES[2:]) if load else FEATURES
    return (["sample", *features] + [f"{q}_{c:.1f}" for q in QUANTITIES for c in BANDS]
            + [f"{level_name(q)}_{c:g}" for q in QUANTITIES for c in NOMINAL])


def _limit_message(params, pad, hi, where, limit):
    return (f"--load-range HI = {hi:.6g} N is beyond the applicability limit of {where} "
            f"({limit:.6g} N, where its rail displacement reaches "
            f"{params.variant(pad).w_limit * 1e3:.4g} mm)")


_SCREENED = {}


def check_load_range(params, settings):
    """Refuse, before any work, an ``HI`` beyond the applicability limit of the band's pads.

    Screened: the 3 × 3 pads ``t_lo, t_hi`` in {1/2 − width/2, 1/2, 1/2 + width/2} (over
    the full band the limit varies between 141.5 and 150 kN for the default set, lowest
    near ``t_lo = 1/2, t_hi = 0``). A drawn pad between them that fails is caught by its
    sample (:func:`evaluate`). Raises :class:`ParameterError` naming the allowed range.
    """
    if settings.load_range is None:
        return
    hi, w = settings.load_range[1], settings.width
    key = (params.digest, params.source, w, hi)
    if key in _SCREENED:
        return
    ts = (0.5 - w / 2, 0.5, 0.5 + w / 2)
    pads = [MixedPad(params.soft, params.stiff, a, name=f"band position t_lo {a:g}, t_hi {b:g}",
                     t_high=b) for a in ts for b in ts]
    for pad in pads:
        v = params.variant(pad)
        if solve_equilibrium(v.law, params.EI, hi).w0 > v.w_limit:
            from .statespace.loadfits import load_limit
            limit, worst = min((load_limit(params, p), k) for k, p in enumerate(pads))
            raise ParameterError(
                _limit_message(params, pads[worst], hi, f"the pad at {pads[worst].name}", limit)
                + f"; allowed with --width {w:g}: 0 < LO <= HI <= {limit:.6g} N")
    _SCREENED[key] = True


def evaluate(params, settings, i):
    """One sample's row (list of floats, in :func:`columns` order)."""
    t_lo, t_hi, *load = draw(settings, i)
    load = load[0] if load else None
    pad = MixedPad(params.soft, params.stiff, t_lo, name=f"sample {i}", t_high=t_hi)
    variant = params.variant(pad)
    if load is not None:  # every drawn pad valid up to HI (w0 grows with the load)
        hi = settings.load_range[1]
        if solve_equilibrium(variant.law, params.EI, hi).w0 > variant.w_limit:
            from .statespace.loadfits import load_limit
            raise ParameterError(
                _limit_message(params, pad, hi, f"sample {i}'s pad (t_lo {t_lo:.6g}, "
                               f"t_hi {t_hi:.6g})", load_limit(params, pad))
                + "; allowed: HI at most the lightest drawn pad's limit (finished rows are "
                "kept; use another --out)")
    # the variant's own fits (equilibrium_of would fit the pad and the ballast again)
    eq = solve_equilibrium(variant.law, params.EI, params.load if load is None else load,
                           w_limit=variant.w_limit)
    psd = None if settings.roughness is None else psd_from_spec(settings.roughness)
    s = band_spectra(params, pad, settings.damping, None, 10.0, 1000.0, equilibrium=eq,
                     speed_ms=settings.speed_ms, psd=psd)
    fit = variant.pad_fit.law
    row = [float(i), t_lo, t_hi, *([] if load is None else [load]), fit.k_elastic,
           fit.k_rigid, eq.w0, eq.l1, eq.l2]
    for q in QUANTITIES:
        row += [float(v) for v in getattr(s, q)]
    levels = s.levels()
    for q in QUANTITIES:  # dB re ISO 1683 (docs/model.md (10.1)), columns named by nominal band
        row += [float(v) for v in levels[level_name(q)]]
    return row


MAX_SAMPLES = 100_000
"""Largest ``--samples``: the 5–95 % percentiles settle within ~1000 samples, and 10⁵ rows
are a table of ~150 MB that a resume reads whole."""
MAX_WORKERS = 64
"""Largest ``--workers`` (and at most twice the cores): each worker is a process of
~150 MB; more workers than cores only add memory."""


def _meta_path(out):
    return Path(out).with_suffix(".meta.json")


def _header(load=False):
    return ",".join(columns(load) + ["check"])


def _has_load(settings):
    return settings is not None and settings.load_range is not None


def _check(settings, values):
    """Checksum of one row: its exact values and the settings it was made with."""
    key = json.dumps(settings.to_dict(), sort_keys=True) + "|" + ",".join(map(repr, values))
    return hashlib.sha256(key.encode()).hexdigest()[:16]


def _line(settings, row):
    return ",".join(repr(v) for v in row) + "," + _check(settings, row) + "\n"


def _valid(parts, settings, load=False):
    """The row of one table line, or None if it cannot be trusted.

    Trusted: complete (every column and the checksum), parseable, finite, a whole
    non-negative sample index whose band positions (and ``load``, a table with the load
    column) are the ones these settings draw, and a checksum that matches the values and
    the settings.
    """
    if len(parts) != len(columns(load)) + 1:
        return None
    try:
        row = [float(x) for x in parts[:-1]]
    except ValueError:
        return None
    if not all(np.isfinite(row)) or row[0] < 0 or row[0] != int(row[0]):
        return None
    if settings is not None and (tuple(row[1:4 if load else 3]) != draw(settings, int(row[0]))
                                 or parts[-1] != _check(settings, row)):
        return None
    return row


def _read(out, settings=None):
    """``(rows, rejected, clean)`` of a study table; ``clean``: nothing to repair."""
    rows, rejected, clean = {}, 0, True
    if not out.exists():
        return rows, rejected, clean
    text = out.read_text(errors="replace")
    lines = text.split("\n")
    load = lines[0] == _header(True) if settings is None else _has_load(settings)
    if lines[0] == _header(not load):  # a table with(out) the load column
        raise ParameterError(f"{out} was made with other settings (load_range); use another "
                             "--out or the same settings")
    if lines[0] != _header(load):
        why = ("an earlier one, without row checksums" if lines[0] == ",".join(columns())
               else "header differs")
        raise ParameterError(f"{out} is not a study table of this version ({why}); "
                             "use another --out")
    clean = text.endswith("\n")
    for line in lines[1:]:
        if not line:
            continue
        row = _valid(line.split(","), settings, load)
        if row is None or int(row[0]) in rows:
            rejected += 1
            clean = False
        else:
            rows[int(row[0])] = row
    return rows, rejected, clean


def load_results(out, settings=None):
    """Trusted rows of ``out`` (dict sample → row); see :func:`_valid` for what is checked.

    Without ``settings`` only the form of the rows is checked (not their checksums).
    """
    return _read(Path(out), settings)[0]


def results_digest(rows, n):
    """sha256 of samples ``0 .. n-1`` in sample order (exact float repr)."""
    h = hashlib.sha256()
    for i in range(n):
        h.update((",".join(repr(v) for v in rows[i]) + "\n").encode())
    return h.hexdigest()


def check_outputs(out):
    """Check a study's table and settings file before any work (see :mod:`railtrack.outputs`)."""
    out = Path(out)
    if out.suffix != ".csv":
        raise ParameterError(f"--out must name a .csv file, got {out}")

    def is_table(p):
        with open(p, errors="replace") as fh:
            return fh.readline().rstrip("\n") in (_header(), _header(True), ",".join(columns()))

    check_file(out, "--out", is_table, "a study table")
    check_file(_meta_path(out), "--out", lambda p: is_marked_json(
        p, "study-settings", lambda d: set(d) == set(StudySettings().to_dict())),
        "a study settings file")
    return out


def _check_meta(out, settings, has_rows):
    meta = _meta_path(out)
    # a settings file whose table was removed describes no rows: start afresh (it said
    # "OUT was made with other settings" of an OUT that does not exist)
    if meta.exists() and (has_rows or out.exists()):
        old = json.loads(meta.read_text())
        old.pop(MARKER, None)
        if old != settings.to_dict():
            new = settings.to_dict()
            diff = sorted(k for k in {*old, *new} if old.get(k) != new.get(k))
            raise ParameterError(f"{out} was made with other settings ({', '.join(diff)}); "
                                 "use another --out or the same settings")
    elif has_rows:
        raise ParameterError(f"{out} has rows but no {meta.name}: the settings they were made "
                             "with are unknown; remove the table (or restore its "
                             f"{meta.name}) to start again")
    else:
        write_json(meta, marked("study-settings", settings.to_dict()))


def _client(workers=None, scheduler=None):
    """A Dask client: an embedded LocalCluster, or an existing scheduler."""
    from dask.distributed import Client, LocalCluster
    if scheduler:
        try:
            return Client(scheduler, timeout="5s"), None
        except (OSError, TimeoutError) as exc:
            raise ParameterError(f"cannot reach the Dask scheduler at {scheduler!r}: "
                                 f"{exc.__class__.__name__}") from None
    check_workers(workers)
    cluster = LocalCluster(n_workers=int(workers), threads_per_worker=1, processes=True,
                           dashboard_address=None, silence_logs=40)
    return Client(cluster), cluster


class StudyRun(tuple):
    """``(rows, computed, reused)`` of :func:`run_study`, with ``.rejected``: the table
    lines a resume could not trust (recomputed)."""

    def __new__(cls, rows, computed, reused, rejected=0):
        self = super().__new__(cls, (rows, computed, reused))
        self.rejected = rejected
        return self


def check_workers(workers):
    """``--workers``: an integer in 1..min(64, 2 × cores)."""
    import os
    top = min(MAX_WORKERS, 2 * (os.cpu_count() or 1))
    return integer("--workers", workers, 1, top,
                   "processes of ~150 MB each; more than the cores only add memory")


def run_study(params, n_samples, out, settings, workers=None, scheduler=None,
              progress=None, serial=False):
    """Compute samples ``0 .. n_samples-1`` into ``out`` (CSV), resuming what is there.

    ``serial=True`` computes in this process (the reference for the Dask path); else
    the samples run on Dask (``workers`` for an embedded LocalCluster, or
    ``scheduler`` for an existing one). Returns ``(rows, computed, reused)``.
    """
    require(isinstance(n_samples, (int, np.integer)) and 0 < n_samples <= MAX_SAMPLES,
            f"--samples must be an integer in 1..{MAX_SAMPLES} (the table is read whole on "
            f"resume), got {n_samples!r}")
    if not serial and not scheduler:
        check_workers(workers)
    out = check_outputs(out)
    settings = dataclasses.replace(settings, parameter_digest=params.digest)
    if settings.damping == "causal":
        params.check_causal()
    check_load_range(params, settings)
    rows, rejected, clean = _read(out, settings)
    _check_meta(out, settings, has_rows=bool(rows) or rejected > 0)
    todo = [i for i in range(n_samples) if i not in rows]
    reused = n_samples - len(todo)
    if not out.exists() or not clean:
        # rewrite without what could not be trusted (a cut or garbled line)
        kept = "".join(_line(settings, rows[i]) for i in rows)
        write_atomic(out, lambda t: t.write_text(_header(_has_load(settings)) + "\n" + kept))
    done = 0

    def record(row, fh):
        nonlocal done
        rows[int(row[0])] = row
        fh.write(_line(settings, row))
        fh.flush()
        done += 1
        if progress:
            progress(done, len(todo))

    with out.open("a") as fh:
        if serial or not todo:
            for i in todo:
                record(evaluate(params, settings, i), fh)
        else:
            from dask.distributed import as_completed
            client, cluster = _client(workers, scheduler)
            try:
                p_remote = client.scatter(params, broadcast=True)
                futures = client.map(evaluate, [p_remote] * len(todo), [settings] * len(todo),
                                     todo, pure=False)
                for fut in as_completed(futures):
                    record(fut.result(), fh)
            except RailtrackError:
                raise
            except Exception as exc:  # a worker died, the scheduler went away, ...
                raise RailtrackError(f"study: Dask computation failed: {exc}") from None
            finally:
                client.close()
                if cluster is not None:
                    cluster.close()
    return StudyRun({i: rows[i] for i in range(n_samples)}, len(todo), reused, rejected)


def summarise(rows):
    """Percentiles, sensitivities and level spread of a study (dict of arrays).

    * percentiles (5, 50, 95) per band of each quantity;
    * sensitivity per band: least-squares slopes of the band level (dB) on
      ``ln k_elastic`` and ``ln k_rigid`` of the pad fit, scaled to dB per +10 % of
      that stiffness (the other held);
    * spread: 95th − 5th percentile of the band level, dB;
    * with a sampled load that varies (rows with the ``load`` column): ``ln F`` joins the
      same least-squares fit, ``{q}_sens_load_db`` its slope in dB per +10 % load (pads
      held), ``{q}_load_span_db`` the fitted change from the lightest to the heaviest
      sampled load (slope × ln(F_max/F_min)), and ``load_min``, ``load_max`` (N). One
      fit for pads and load: the three slopes are read side by side in the same unit, and
      the load, drawn independently of the pads, does not bias the pads' slopes;
    * and, since the load moves the track resonances (an effect a slope averages away),
      load quartiles: ``load_bin_edges`` (N, 5 values: the 0, 25, 50, 75, 100 %
      percentiles of the sampled loads) and ``{level}_by_load_db`` (4 × bands): median
      band level of the samples in each quartile minus the median of all samples, dB.
    """
    data = np.array([rows[i] for i in sorted(rows)])
    has_load = data.shape[1] == len(columns(True))
    cols = columns(has_load)
    nb = len(BANDS)
    X = np.column_stack([np.ones(len(data)), np.log(data[:, cols.index("k_elastic")]),
                         np.log(data[:, cols.index("k_rigid")])])
    out = {"band_centre": BANDS, "band_nominal": NOMINAL}
    if has_load:
        F = data[:, cols.index("load")]
        out["load_min"], out["load_max"] = float(F.min()), float(F.max())
        if F.max() > F.min():  # a fixed load (LO = HI) has no slope to fit
            X = np.column_stack([X, np.log(F)])
    for q in QUANTITIES:
        j = cols.index(f"{q}_{BANDS[0]:.1f}")
        v = data[:, j:j + nb]
        out[f"{q}_p5"], out[f"{q}_p50"], out[f"{q}_p95"] = np.percentile(v, [5, 50, 95], axis=0)
        level = band_levels({q: v})[level_name(q)]
        lq = level_name(q)  # percentiles of the level in dB re ISO 1683
        out[f"{lq}_p5"], out[f"{lq}_p50"], out[f"{lq}_p95"] = np.percentile(level, [5, 50, 95],
                                                                          axis=0)
        out[f"{q}_spread_db"] = np.percentile(level, 95, axis=0) - np.percentile(level, 5, axis=0)
        if len(data) >= X.shape[1] + 1:
            coef = np.linalg.lstsq(X, level, rcond=None)[0]
            per_10 = np.log(1.1)
            out[f"{q}_sens_elastic_db"] = coef[1] * per_10
            out[f"{q}_sens_rigid_db"] = coef[2] * per_10
            if X.shape[1] == 4:
                out[f"{q}_sens_load_db"] = coef[3] * per_10
                out[f"{q}_load_span_db"] = coef[3] * np.log(F.max() / F.min())
                edges = np.percentile(F, [0, 25, 50, 75, 100])
                k = np.searchsorted(edges[1:-1], F, side="right")  # quartile of each sample
                out["load_bin_edges"] = edges
                out[f"{lq}_by_load_db"] = np.array(
                    [np.median(level[k == b], axis=0) for b in range(4)]) - np.median(level, axis=0)
    return out


