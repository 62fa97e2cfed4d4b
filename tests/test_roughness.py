"""Roughness inputs: named spectra, EN 15610 level tables, measured profiles (docs/model.md 6, 10)."""
import json

import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.cli import main
from railtrack.frequency.roughness import NAMED_SPECTRA, TabulatedLevels, psd_from_spec, read_levels_csv

G3 = 10 ** 0.1  # ratio of neighbouring base-10 1/3-octave band centres


def band_level(psd, lam_c):
    """Level (dB re 1 µm) of ``psd`` integrated over the 1/3-octave wavelength band at lam_c."""
    Om = 2 * np.pi / lam_c
    ms = quad(psd, Om / G3 ** 0.5, Om * G3 ** 0.5, epsrel=1e-12, limit=200)[0]
    return 10 * np.log10(ms / 1e-12)


def test_tabulated_levels_return_each_band_exactly():
    lam = 10.0 ** (-np.arange(6, 17) / 10)  # 0.25 m ... 0.025 m, exact centres
    lev = np.array([15.0, 13.0, 11.0, 9.0, 7.0, 4.9, 2.9, 0.9, -1.1, -3.2, -5.0])
    psd = TabulatedLevels(tuple(lam), tuple(lev))
    got = np.array([band_level(psd, l) for l in lam])
    err = np.max(np.abs(got - lev))
    assert err < 1e-9, f"max band level error {err:.3g} dB"


def test_iso3095_levels_from_the_psd_band_integrals():
    psd = NAMED_SPECTRA["iso3095"]
    # nominal wavelengths of the table, mm (CNOSSOS-EU Table G-1), to exact band centres
    lam = 10.0 ** (np.rint(10 * np.log10(np.asarray(psd.wavelength))) / 10)
    got = np.array([band_level(psd, l) for l in lam])
    err = np.max(np.abs(got - np.asarray(psd.level_db)))
    assert err < 1e-9, f"max band level error {err:.3g} dB"
    assert len(psd.wavelength) == 35 and "ISO 3095:2013" in psd.source


def test_levels_beyond_the_table_continue_the_end_slopes():
    # a straight level line L = 2 - 1.5 (x + 10) in the band number x: exact beyond the table
    x = np.arange(-16, -9)
    psd = TabulatedLevels(tuple(10.0 ** (x / 10)), tuple(2 - 1.5 * (x + 10)))
    for xo in (-21, -18, -17, -9, -7, -4):
        want = 2 - 1.5 * (xo + 10)
        assert band_level(psd, 10.0 ** (xo / 10)) == pytest.approx(want, rel=1e-9, abs=1e-9)


def test_spectrum_roughness_bands_equal_the_iso_table(capsys):
    # at V = 10^1.6 m/s a frequency band f maps exactly onto the wavelength band V/f
    V = 10 ** 1.6
    assert main(["spectrum", "--pad", "medium", "--speed", repr(V * 3.6),
                 "--roughness-spectrum", "iso3095", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["roughness_source"]["name"] == "iso3095"
    assert "ISO 3095:2013" in doc["roughness_source"]["source"]
    f = np.array(doc["band_centre"])
    level = 20 * np.log10(np.array(doc["roughness_rms"]) / 1e-6)
    table = {int(np.rint(10 * np.log10(l))): L for l, L in
             zip(NAMED_SPECTRA["iso3095"].wavelength, NAMED_SPECTRA["iso3095"].level_db)}
    xb = np.rint(10 * np.log10(V / f)).astype(int)
    inside = np.array([x in table for x in xb])
    assert inside.sum() >= 15
    err = np.max(np.abs(level[inside] - [table[x] for x in xb[inside]]))
    assert err < 1e-9, f"max band level error {err:.3g} dB"


def test_levels_file_is_the_same_spectrum(tmp_path, capsys):
    iso = NAMED_SPECTRA["iso3095"]
    f = tmp_path / "levels.csv"
    f.write_text("# EN 15610 report\nwavelength_m,level_db\n" +
                 "".join(f"{float(l)!r},{float(L)!r}\n"
                         for l, L in zip(iso.wavelength, iso.level_db)))
    docs = []
    for extra in (["--roughness-levels", str(f)], ["--roughness-spectrum", "iso3095"]):
        assert main(["spectrum", "--pad", "soft", "--json", *extra]) == 0
        docs.append(json.loads(capsys.readouterr().out))
    assert docs[0]["roughness_source"]["source"] == str(f)
    assert docs[0]["contact_force_rms"] == docs[1]["contact_force_rms"]
    assert read_levels_csv(f).level_db == iso.level_db


def test_default_roughness_is_named(capsys):
    assert main(["spectrum", "--pad", "medium", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["roughness_source"]["name"] == "parameter-set"
    assert doc["roughness_source"]["model"] == "rational"


LEVEL_CASES = [
    ("wavelength,level\n0.1,1\n0.08,2\n", "line 1: header must be 'wavelength_m,level_db'"),
    ("wavelength_m,level_db\n0.1,1\n", "needs at least 2 data rows"),
    ("wavelength_m,level_db\n0.1,1\n0.08,nan\n", "line 3: values must be finite"),
    ("wavelength_m,level_db\n0.1,1\n0.08,2\n0.1,3\n", "line 4: wavelength 0.1 m after 0.08 m"),
    ("wavelength_m,level_db\n0.1,1\n0.063,2\n", "line 3: wavelength 0.063 m after 0.1 m"),
    ("wavelength_m,level_db\n0.1,1\n0.09,2\n", "line 3: wavelength 0.09 m is not a 1/3-octave"),
    ("wavelength_m,level_db\n0.1,1\n0.08,250\n", "line 3: level must be finite, within -100"),
    ("wavelength_m,level_db\n0.1,1\n0.08\n", "line 3: expected two numbers"),
]


@pytest.mark.parametrize("text,needle", LEVEL_CASES)
def test_bad_levels_file(tmp_path, capsys, text, needle):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    code = main(["spectrum", "--pad", "medium", "--roughness-levels", str(f)])
    captured = capsys.readouterr()
    assert code == 2 and captured.out == ""
    assert captured.err.startswith(f"railtrack: error: --roughness-levels {f}")
    assert needle in captured.err and len(captured.err.strip().splitlines()) == 1, captured.err


def test_missing_levels_file(tmp_path, capsys):
    code = main(["spectrum", "--pad", "medium", "--roughness-levels", str(tmp_path / "no.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "no.csv: cannot read" in err


def write_profile(path, x, r):
    path.write_text("x_m,r_m\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(x, r)))


def test_profile_sinusoid_gives_its_harmonic(tmp_path, capsys):
    V = 160 / 3.6
    lam, a = V / 250.0, 3e-6  # 250 Hz, a whole number of periods in 0.04 s
    x = np.arange(0, V * 0.05, lam / 32)
    prof = tmp_path / "p.csv"
    write_profile(prof, x, a * np.sin(2 * np.pi * x / lam))
    out = tmp_path / "run.csv"
    assert main(["simulate", "--pad", "medium", "--roughness-profile", str(prof), "--speed", "160",
                 "--duration", "0.04", "--step", "2e-5", "--ramp", "0", "--in-process",
                 "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    data = np.genfromtxt(out, delimiter=",", names=True)
    r = data["roughness"][:-1]  # 2000 samples = 10 periods
    R = np.fft.rfft(r) * 2 / r.size
    k = int(round(250 * 0.04))
    amp_err = abs(abs(R[k]) / a - 1)
    # cubic spline at λ/32: error about (2π/32)^4/384 = 4e-6 of the amplitude
    assert amp_err < 1e-5, f"harmonic amplitude error {amp_err:.3g}"
    # sin(2π V t/λ): phase -90 degrees at the cosine reference
    assert np.angle(R[k]) == pytest.approx(-np.pi / 2, abs=2e-7)
    others = np.delete(np.abs(R), k).max() / a
    print(f"amplitude error {amp_err:.3g}, phase {np.angle(R[k]) + np.pi / 2:.3g}, "
          f"others {others:.3g}")
    assert others < 5e-6, f"largest other harmonic {others:.3g} of the amplitude"
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["roughness"] == "profile"
    assert meta["roughness_source"]["name"] == "profile"
    assert meta["roughness_source"]["source"] == str(prof)


def test_random_roughness_named_in_the_sidecar(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["simulate", "--pad", "medium", "--roughness", "random", "--roughness-spectrum",
                 "iso3095", "--duration", "0.01", "--step", "5e-5", "--in-process",
                 "--out", str(out), "--json"]) == 0
    capsys.readouterr()
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["roughness"] == "random" and meta["roughness_source"]["name"] == "iso3095"


PROFILE_CASES = [
    (np.arange(0, 3, 0.05), "spacing 0.05 m resolves roughness only up to speed/(2 dx) = 444.4 Hz"),
    (np.arange(0, 0.5, 0.005), "the profile covers 0.495 m, the run needs speed x duration"),
    (np.r_[0.0, 0.01, 0.005, *np.arange(0.02, 3, 0.005)], "line 4: x_m must increase strictly"),
    (np.arange(0, 0.015, 0.005), "needs at least 4 data rows"),
]


@pytest.mark.parametrize("x,needle", PROFILE_CASES)
def test_bad_profile(tmp_path, capsys, x, needle):
    prof = tmp_path / "p.csv"
    write_profile(prof, x, np.zeros_like(x))
    out = tmp_path / "run.csv"
    code = main(["simulate", "--pad", "medium", "--roughness-profile", str(prof), "--speed", "160",
                 "--duration", "0.05", "--step", "2e-5", "--in-process", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith(f"railtrack: error: --roughness-profile {prof}")
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("argv,needle", [
    (["--roughness", "harmonic", "--frequency", "50", "--roughness-spectrum", "iso3095"],
     "set the PSD of --roughness random, not of --roughness harmonic"),
    (["--roughness", "profile"], "--roughness profile needs --roughness-profile FILE.csv"),
    ([], "the following arguments are required: --roughness"),
])
def test_roughness_option_errors(tmp_path, capsys, argv, needle):
    out = tmp_path / "run.csv"
    code = main(["simulate", "--pad", "medium", "--duration", "0.01", "--step", "2e-5",
                 "--in-process", "--out", str(out), *argv])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err


def test_study_with_levels_scales_with_the_roughness(tmp_path, capsys):
    # the model is linear in the roughness: +6 dB on every band scales every band rms by 10^0.3
    iso = NAMED_SPECTRA["iso3095"]
    f = tmp_path / "plus6.csv"
    f.write_text("wavelength_m,level_db\n" + "".join(
        f"{float(l)!r},{float(L) + 6.0!r}\n" for l, L in zip(iso.wavelength, iso.level_db)))
    tables = []
    for name, extra in (("a", ["--roughness-spectrum", "iso3095"]),
                        ("b", ["--roughness-levels", str(f)])):
        out = tmp_path / f"{name}.csv"
        assert main(["study", "--samples", "2", "--serial", "--out", str(out), "--json",
                     *extra]) == 0
        assert json.loads(capsys.readouterr().out)["roughness"] in ("iso3095", "levels-file")
        tables.append(np.genfromtxt(out, delimiter=",", names=True))
    a, b = tables
    bands = [n for n in a.dtype.names if n.endswith(tuple("0123456789")) and "_rms_" in n]
    ratio = np.array([b[n] / a[n] for n in bands])
    err = np.max(np.abs(ratio / 10 ** 0.3 - 1))
    assert len(bands) == 63 and err < 1e-12, f"max relative deviation {err:.3g}"
    # a table made with one roughness does not resume with another
    code = main(["study", "--samples", "2", "--serial", "--out", str(tmp_path / "a.csv")])
    err_text = capsys.readouterr().err
    assert code == 2 and "other settings (roughness)" in err_text, err_text


def test_figures_take_the_roughness(tmp_path, capsys, monkeypatch):
    import railtrack.plots
    seen = {}

    def fake(p, out, progress=None, fmt="png"):
        seen["p"] = p
        return []

    monkeypatch.setattr(railtrack.plots, "paper_figures", fake)
    assert main(["figures", "--out", str(tmp_path), "--roughness-spectrum", "iso3095",
                 "--json"]) == 0
    capsys.readouterr()
    psd = psd_from_spec(seen["p"].roughness)
    assert seen["p"].roughness["name"] == "iso3095"
    assert psd.level_db == NAMED_SPECTRA["iso3095"].level_db


def test_levels_file_with_a_byte_order_mark_reads_the_same(tmp_path):
    # review: a spreadsheet's "CSV UTF-8" (BOM first) was refused with an invisible header
    iso = NAMED_SPECTRA["iso3095"]
    body = "wavelength_m,level_db\n" + "".join(
        f"{float(l)!r},{float(L)!r}\n" for l, L in zip(iso.wavelength, iso.level_db))
    f = tmp_path / "bom.csv"
    f.write_bytes(b"\xef\xbb\xbf" + body.encode())
    assert read_levels_csv(f).level_db == iso.level_db


def test_a_wheel_flat_longer_than_the_wheel_diameter_is_refused(tmp_path, capsys):
    # review: a 5 m flat on a 0.5 m radius wheel ran with a 3.1 m deep "flat"
    code = main(["simulate", "--pad", "medium", "--roughness", "defect", "--defect", "flat",
                 "--length", "5", "--duration", "0.01", "--step", "1e-4", "--in-process",
                 "--out", str(tmp_path / "r.csv")])
    err = capsys.readouterr().err
    assert code == 2 and "shorter than its diameter" in err and "--length 5 m" in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "r.csv").exists()
