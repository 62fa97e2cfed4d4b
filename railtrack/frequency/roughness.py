"""Roughness power spectral densities (docs/model.md section 6).

All PSDs are one-sided, of the combined wheel and rail roughness, in wavenumber
``Ω = 2π/λ`` (rad/m): ``S_r(Ω)`` in m²/(rad/m). At speed ``V`` the temporal PSD is
``S_r(ω) = S_r(Ω = ω/V)/V``, in m²/(rad/s).
"""
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, positive, require

__all__ = ["PowerLaw", "RationalPSD", "TabulatedLevels", "psd_from_spec", "temporal_psd",
           "NAMED_SPECTRA", "named_spectrum", "read_levels_csv", "read_profile_csv",
           "describe", "spec_of", "LEVEL_RANGE"]

R0 = 1e-6  # reference roughness of the levels, m (ISO 1683 / EN 15610)
LEVEL_RANGE = (-100.0, 100.0)  # accepted levels, dB re 1 µm (10 pm to 0.1 m rms)


@dataclass(frozen=True)
class PowerLaw:
    """``S(Ω) = A (Ω/Ω_0)^(-n)``."""

    A: float
    """PSD at Ω_0, m²/(rad/m)."""
    n: float
    """Exponent."""
    Omega_0: float = 1.0
    """Reference wavenumber, rad/m."""

    def __call__(self, Omega):
        return self.A * (np.asarray(Omega, dtype=float) / self.Omega_0) ** (-self.n)


@dataclass(frozen=True)
class RationalPSD:
    """Track-irregularity form ``S(Ω) = A Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²))``.

    The vertical-profile PSD of the German (DB) high-speed track spectrum; ``A`` in
    m·rad (one-sided).
    """

    A: float
    Omega_c: float
    Omega_r: float

    def __call__(self, Omega):
        O2 = np.asarray(Omega, dtype=float) ** 2
        return self.A * self.Omega_c ** 2 / ((O2 + self.Omega_r ** 2) * (O2 + self.Omega_c ** 2))


@dataclass(frozen=True)
class TabulatedLevels:
    """1/3-octave roughness levels ``L = 10 log10(r_rms²/r_0²)``, r_0 = 1 µm, versus wavelength.

    As EN 15610 reports them: one level per base-10 1/3-octave wavelength band (exact
    centres ``10^(x/10)`` m; the nominal values 31.5 mm, 25 mm, ... are accepted within
    2 %), contiguous, in either order. The PSD is constant inside each band, ``S = r_rms²
    / ΔΩ`` with ``ΔΩ = Ω_c (10^0.05 − 10^−0.05)``, so every band integral returns its
    tabulated level exactly. Beyond the table the band levels continue with the slope
    (dB per band) of the two end bands, the PSD again constant in each band.
    """

    wavelength: tuple
    """Band-centre wavelengths, m."""
    level_db: tuple
    """Levels, dB re 1 µm."""
    name: str = "tabulated"
    """What the table is (shown in every output)."""
    source: str = ""
    """Where the values come from."""

    def __post_init__(self):
        x, _ = _band_indices(self.wavelength, self.level_db, "tabulated roughness")

    def bands(self):
        """``(Omega_lower, Omega_upper, S)`` per band, increasing wavenumber; rad/m, m²/(rad/m)."""
        x, lev = _band_indices(self.wavelength, self.level_db, "tabulated roughness")
        order = np.argsort(-x)  # decreasing wavelength = increasing wavenumber
        return _band_psd(x[order], lev[order])

    def wavelength_range(self):
        """Outer band edges of the table, m: ``(shortest, longest)``."""
        lo, hi, _ = self.bands()
        return 2 * np.pi / hi[-1], 2 * np.pi / lo[0]

    def __call__(self, Omega):
        x, lev = _band_indices(self.wavelength, self.level_db, "tabulated roughness")
        order = np.argsort(x)
        x, lev = x[order], lev[order]
        Om = np.asarray(Omega, dtype=float)
        # band of each wavenumber: λ = 2π/Ω in [10^((xb-1/2)/10), 10^((xb+1/2)/10)] m
        xb = np.rint(10 * np.log10(2 * np.pi / np.maximum(Om, 1e-300)))
        inside = np.interp(xb, x, lev)  # exact on the table's own band numbers
        # beyond the table the levels continue the end bands' slope, dB per band
        below = lev[0] + (lev[1] - lev[0]) * (xb - x[0])
        above = lev[-1] + (lev[-1] - lev[-2]) * (xb - x[-1])
        L = np.where(xb < x[0], below, np.where(xb > x[-1], above, inside))
        return _band_psd(xb, L)[2]


def _band_psd(x, level_db):
    """Band edges (rad/m) and the constant PSD of bands ``λ_c = 10^(x/10)`` m at ``level_db``."""
    Om = 2 * np.pi / 10.0 ** (np.asarray(x, dtype=float) / 10)
    lo, hi = Om * 10 ** -0.05, Om * 10 ** 0.05
    return lo, hi, R0 ** 2 * 10 ** (np.asarray(level_db, dtype=float) / 10) / (hi - lo)


def _band_indices(wavelength, level_db, what):
    """Band numbers ``x`` (λ = 10^(x/10) m) and levels of a table; errors name the row."""
    lam = np.asarray(wavelength, dtype=float).ravel()
    lev = np.asarray(level_db, dtype=float).ravel()
    require(lam.size == lev.size, f"{what}: {lam.size} wavelengths but {lev.size} levels")
    require(lam.size >= 2, f"{what}: needs at least 2 bands, got {lam.size}")
    for i, (l, L) in enumerate(zip(lam, lev)):
        require(np.isfinite(l) and l > 0, f"{what}: row {i + 1}: wavelength must be finite "
                f"and > 0 m, got {l}")
        require(np.isfinite(L) and LEVEL_RANGE[0] <= L <= LEVEL_RANGE[1],
                f"{what}: row {i + 1}: level must be finite, within {LEVEL_RANGE[0]:g} to "
                f"{LEVEL_RANGE[1]:g} dB re 1 um, got {L}")
    xf = 10 * np.log10(lam)
    x = np.rint(xf)
    for i in range(lam.size):
        require(abs(xf[i] - x[i]) <= 10 * np.log10(1.02),
                f"{what}: row {i + 1}: wavelength {lam[i]:g} m is not a 1/3-octave band "
                f"centre (10^(x/10) m, e.g. 0.0315, 0.025, 0.02 m) within 2 %")
    step = np.diff(x)
    direction = step[0]
    for i, s in enumerate(step):
        require(s in (-1, 1) and s == direction,
                f"{what}: row {i + 2}: wavelength {lam[i + 1]:g} m after {lam[i]:g} m: "
                "wavelengths must run monotonically through contiguous 1/3-octave bands")
    return x, lev


def psd_from_spec(spec):
    """Build a PSD from a parameter-file table ``{model = ..., ...}``."""
    model = spec.get("model")
    try:
        if model == "power":
            return PowerLaw(positive("roughness.A", spec["A"]), float(spec["n"]),
                            positive("roughness.Omega_0", spec.get("Omega_0", 1.0)))
        if model == "rational":
            return RationalPSD(positive("roughness.A", spec["A"]),
                               positive("roughness.Omega_c", spec["Omega_c"]),
                               positive("roughness.Omega_r", spec["Omega_r"]))
        if model == "tabulated":
            return TabulatedLevels(tuple(spec["wavelength"]), tuple(spec["level_db"]),
                                   spec.get("name", "tabulated"), spec.get("source", ""))
    except KeyError as exc:
        raise ParameterError(f"roughness model {model!r}: missing key {exc}") from None
    raise ParameterError(f"unknown roughness model {model!r}; allowed: power, rational, tabulated")


def temporal_psd(psd, omega, speed):
    """``S_r(ω) = S_r(ω/V)/V``, m²/(rad/s), at ``omega`` (rad/s) and speed ``speed`` (m/s)."""
    speed = positive("speed", speed, "m/s")
    return psd(np.asarray(omega, dtype=float) / speed) / speed


# --- named spectra ----------------------------------------------------------------------
# Wavelengths (m) of the CNOSSOS-EU roughness tables, 2000 mm down to 0.8 mm.
_CNOSSOS_WAVELENGTH = tuple(v * 1e-3 for v in (
    2000, 1600, 1250, 1000, 800, 630, 500, 400, 315, 250, 200, 160, 125, 100, 80, 63, 50, 40,
    31.5, 25, 20, 16, 12.5, 10, 8, 6.3, 5, 4, 3.15, 2.5, 2, 1.6, 1.25, 1, 0.8))
_CNOSSOS_SOURCE = (
    "Directive (EU) 2015/996 (CNOSSOS-EU), Annex II, Appendix G, Table G-1, rail roughness "
    "L_r,TR,i (dB re 1 um), as replaced by Commission Delegated Directive (EU) 2021/1226, "
    "OJ L 269, 28.7.2021, pp. 99-100 (point (20)(a)); column {col}. Values taken from two "
    "public transcriptions of that table which agree value for value; the ISO 3095:2013 text "
    "itself (not public) was not read, so which of these bands ISO 3095 tabulates and which "
    "CNOSSOS-EU extends (e.g. the flat 17.1 dB above 400 mm) is not checked here.")
NAMED_SPECTRA = {
    "iso3095": TabulatedLevels(
        _CNOSSOS_WAVELENGTH,
        (17.1, 17.1, 17.1, 17.1, 17.1, 17.1, 17.1, 17.1, 15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9,
         0.9, -1.1, -3.2, -5.0, -5.6, -6.2, -6.8, -7.4, -8.0, -8.6, -9.2, -9.8, -10.4, -11.0,
         -11.6, -12.2, -12.8, -13.4, -14.0, -14.0),
        "iso3095", "ISO 3095:2013 limit spectrum of rail roughness, 1/3-octave levels, as "
        "CNOSSOS-EU tabulates it: " + _CNOSSOS_SOURCE.format(
            col="'EN ISO 3095:2013 (Well maintained and very smooth)' (class E)")),
    "average-network": TabulatedLevels(
        _CNOSSOS_WAVELENGTH,
        (35.0, 31.0, 28.0, 25.0, 23.0, 20.0, 17.0, 13.5, 10.5, 9.0, 6.5, 5.5, 5.0, 3.5, 2.0,
         0.1, -0.2, -0.3, -0.8, -3.0, -5.0, -7.0, -8.0, -9.0, -10.0, -12.0, -13.0, -14.0,
         -15.0, -16.0, -17.0, -18.0, -19.0, -19.0, -19.0),
        "average-network", "CNOSSOS-EU rail roughness of an average network: " +
        _CNOSSOS_SOURCE.format(col="'Average network (Normally maintained smooth)' (class M)")),
}


def named_spectrum(name, params=None):
    """The PSD called ``name``: a key of :data:`NAMED_SPECTRA`, or ``"parameter-set"``
    (the ``[roughness]`` table of ``params``)."""
    if name == "parameter-set":
        require(params is not None, "roughness 'parameter-set' needs a parameter set")
        return psd_from_spec(params.roughness)
    allowed = ", ".join(["parameter-set", *NAMED_SPECTRA])
    require(name in NAMED_SPECTRA, f"--roughness-spectrum: unknown spectrum {name!r}; "
            f"allowed: {allowed}")
    return NAMED_SPECTRA[name]


def _read_table(path, header, what, min_rows):
    """Rows of a two-column numeric CSV with the given header; '#' lines are comments."""
    from pathlib import Path
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8-sig").splitlines()  # spreadsheets add a BOM
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{what} {path}: cannot read ({exc.__class__.__name__}: "
                             f"{exc.strerror if isinstance(exc, OSError) else exc})") from None
    rows = [(i + 1, ln) for i, ln in enumerate(lines)
            if ln.strip() and not ln.lstrip().startswith("#")]
    require(rows, f"{what} {path}: empty; expected the header '{','.join(header)}'")
    line_no, head = rows[0]
    got = [c.strip() for c in head.split(",")]
    require(got == list(header), f"{what} {path}: line {line_no}: header must be "
            f"'{','.join(header)}', got '{head.strip()}'")
    values = []
    for line_no, ln in rows[1:]:
        cells = ln.split(",")
        try:
            a, b = (float(c) for c in cells)
        except ValueError:
            raise ParameterError(f"{what} {path}: line {line_no}: expected two numbers "
                                 f"({','.join(header)}), got '{ln.strip()}'") from None
        if not (np.isfinite(a) and np.isfinite(b)):
            raise ParameterError(f"{what} {path}: line {line_no}: values must be finite, "
                                 f"got '{ln.strip()}'")
        values.append((line_no, a, b))
    require(len(values) >= min_rows, f"{what} {path}: needs at least {min_rows} data rows, "
            f"got {len(values)}")
    return values


def read_levels_csv(path):
    """1/3-octave roughness levels from a CSV ``wavelength_m,level_db`` (dB re 1 µm).

    One row per band, as EN 15610 reports them (see :class:`TabulatedLevels`); lines
    starting with ``#`` are comments. Errors name the file and the line.
    """
    values = _read_table(path, ("wavelength_m", "level_db"), "--roughness-levels", 2)
    lines = [v[0] for v in values]
    lam = np.array([v[1] for v in values])
    lev = np.array([v[2] for v in values])
    try:
        return TabulatedLevels(tuple(lam), tuple(lev), "levels-file", str(path))
    except ParameterError as exc:  # name the file and its line rather than the table row
        msg = str(exc).replace("tabulated roughness", f"--roughness-levels {path}")
        import re
        msg = re.sub(r"row (\d+)", lambda m: f"line {lines[int(m.group(1)) - 1]}", msg)
        raise ParameterError(msg) from None


def read_profile_csv(path):
    """Roughness profile ``x_m,r_m`` (m, m; r positive where it compresses the contact).

    ``x`` strictly increasing, at least 4 rows. Returns ``(x, r)``, each shape (n,).
    """
    values = _read_table(path, ("x_m", "r_m"), "--roughness-profile", 4)
    x = np.array([v[1] for v in values])
    r = np.array([v[2] for v in values])
    for k in np.flatnonzero(np.diff(x) <= 0):
        raise ParameterError(f"--roughness-profile {path}: line {values[k + 1][0]}: x_m must "
                             f"increase strictly, got {x[k + 1]:g} after {x[k]:g} m")
    for k in np.flatnonzero(np.abs(r) > 0.01):
        raise ParameterError(f"--roughness-profile {path}: line {values[k][0]}: |r_m| must be "
                             f"at most 0.01 m, got {r[k]:g} (is it in m?)")
    return x, r


def describe(psd):
    """JSON description of a roughness PSD: name, source, model and its numbers."""
    if isinstance(psd, TabulatedLevels):
        shortest, longest = psd.wavelength_range()
        return {"name": psd.name, "source": psd.source, "model": "tabulated 1/3-octave levels",
                "wavelength_m": [float(v) for v in psd.wavelength],
                "level_db": [float(v) for v in psd.level_db], "level_reference_m": R0,
                "table_wavelength_range_m": [float(shortest), float(longest)],
                "beyond_table": "levels continue the slope of the two end bands, dB per band"}
    if isinstance(psd, RationalPSD):
        return {"name": "parameter-set", "model": "rational", "A": psd.A,
                "Omega_c": psd.Omega_c, "Omega_r": psd.Omega_r,
                "units": "S(Omega) = A Omega_c^2/((Omega^2+Omega_r^2)(Omega^2+Omega_c^2)), "
                         "m^2/(rad/m), Omega in rad/m"}
    if isinstance(psd, PowerLaw):
        return {"name": "parameter-set", "model": "power", "A": psd.A, "n": psd.n,
                "Omega_0": psd.Omega_0,
                "units": "S(Omega) = A (Omega/Omega_0)^-n, m^2/(rad/m), Omega in rad/m"}
    return {"name": type(psd).__name__}


def spec_of(psd):
    """Parameter-file table of a PSD (inverse of :func:`psd_from_spec`), JSON-ready."""
    if isinstance(psd, TabulatedLevels):
        return {"model": "tabulated", "wavelength": [float(v) for v in psd.wavelength],
                "level_db": [float(v) for v in psd.level_db], "name": psd.name,
                "source": psd.source}
    if isinstance(psd, RationalPSD):
        return {"model": "rational", "A": psd.A, "Omega_c": psd.Omega_c, "Omega_r": psd.Omega_r}
    if isinstance(psd, PowerLaw):
        return {"model": "power", "A": psd.A, "n": psd.n, "Omega_0": psd.Omega_0}
    raise ParameterError(f"no parameter-file form for roughness {type(psd).__name__}")
