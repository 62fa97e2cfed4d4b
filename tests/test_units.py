"""The field's conventions: speed units in the API, levels in dB re ISO 1683 at nominal band
labels (docs/model.md (10.1), (10.2)), CSV and text tables that parse."""
import csv
import io
import json

import numpy as np
import pytest
from scipy.integrate import quad

from railtrack.cli import main
from railtrack.timedomain.compare import Comparison, compare_random
from railtrack.errors import ParameterError
from railtrack.frequency.receptance import rail_receptance
from railtrack.frequency.interaction import track_frfs
from railtrack.frequency.roughness import psd_from_spec
from railtrack.frequency.spectra import band_spectra, third_octave_bands
from railtrack.study import StudySettings, columns, evaluate, summarise

# IEC 61260-1 nominal labels of the bands 10 Hz - 1 kHz, written out
NOMINAL = [10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80, 100, 125, 160, 200, 250, 315, 400,
           500, 630, 800, 1000]
REF = {"wheel_velocity": 1e-9, "rail_velocity": 1e-9, "contact_force": 1e-6}  # ISO 1683


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --- one speed unit in the Python API ----------------------------------------------------

@pytest.mark.parametrize("call", [
    lambda p: band_spectra(p, "medium", speed=160),
    lambda p: band_spectra(p, "medium", "hysteretic", 44.4),  # positional: as ambiguous
    lambda p: compare_random(p, "medium", 160),
    lambda p: StudySettings(speed=160),
])
def test_bare_speed_is_refused(params, call):
    with pytest.raises(ParameterError) as exc:
        call(params)
    msg = str(exc.value)
    assert "ambiguous" in msg and "speed_kmh=" in msg and "speed_ms=" in msg and "\n" not in msg


def test_both_speed_units_at_once_are_refused(params):
    with pytest.raises(ParameterError, match="speed_kmh= or speed_ms=, not both"):
        band_spectra(params, "medium", speed_kmh=160, speed_ms=44.4)
    with pytest.raises(ParameterError, match="speed_kmh must be finite and > 0 km/h"):
        band_spectra(params, "medium", speed_kmh=-1)


def test_speed_kmh_is_km_per_hour(params):
    # roughness band rms at V: sqrt(∫ S_r(Ω) dΩ) over Ω = 2π f / V for the band's f
    # (independent quadrature of the wavenumber PSD; 120 m/s instead of 120 km/h would be
    # a factor 3.6 on the wavenumber band)
    s = band_spectra(params, "medium", speed_kmh=120.0, f_lo=31.5, f_hi=630.0)
    same = band_spectra(params, "medium", speed_ms=120.0 / 3.6, f_lo=31.5, f_hi=630.0)
    assert np.array_equal(s.contact_force_rms, same.contact_force_rms)
    psd = psd_from_spec(params.roughness)
    V = 120.0 / 3.6
    _, lo, hi = third_octave_bands(31.5, 630.0)
    ref = np.sqrt([quad(psd, 2 * np.pi * a / V, 2 * np.pi * b / V, epsrel=1e-12)[0]
                   for a, b in zip(lo, hi)])
    err = np.max(np.abs(s.roughness_rms / ref - 1))
    assert err < 1e-9, f"roughness band rms at 120 km/h vs quadrature: {err:.2e}"
    default = band_spectra(params, "medium", f_lo=31.5, f_hi=630.0)  # the set's 160 km/h
    assert np.array_equal(default.contact_force_rms,
                          band_spectra(params, "medium", speed_kmh=160.0, f_lo=31.5,
                                       f_hi=630.0).contact_force_rms)


def test_study_settings_speed(params):
    s = StudySettings(seed=1, speed_kmh=160)
    assert s.speed_ms == pytest.approx(160 / 3.6, rel=1e-15, abs=0)
    assert s.to_dict()["speed"] == s.speed_ms  # settings file key stays "speed" (m/s)
    assert StudySettings(seed=1, speed_ms=160 / 3.6) == s


# --- spectrum: nominal bands and levels ----------------------------------------------------

def test_spectrum_json_levels_and_nominal_bands(capsys):
    code, out, err = run(capsys, "spectrum", "--pad", "medium", "--speed", "160", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["band_nominal"] == NOMINAL
    for q, ref in REF.items():
        rms = np.array(doc[f"{q}_rms"])
        level = np.array(doc[f"{q}_level"])
        expect = 20 * np.log10(rms / ref)
        assert np.max(np.abs(level - expect)) < 1e-9, q
    assert doc["units"]["rail_velocity_level"] == "dB re 1e-9 m/s"
    assert doc["units"]["contact_force_level"] == "dB re 1e-6 N"
    assert doc["speed"] == pytest.approx(160 / 3.6, rel=1e-15, abs=0)


def test_band_spectra_levels(params):
    s = band_spectra(params, "soft", f_lo=31.5, f_hi=630.0)
    lv = s.levels()
    assert s.band_nominal.tolist() == NOMINAL[5:19]
    assert lv["wheel_velocity_level"] == pytest.approx(
        20 * np.log10(s.wheel_velocity_rms / 1e-9), rel=1e-12, abs=0)
    assert lv["roughness_level"] == pytest.approx(20 * np.log10(s.roughness_rms / 1e-6),
                                                  rel=1e-12, abs=0)


def test_compare_table_has_levels_and_nominal_bands():
    centre, _, _ = third_octave_bands(31.5, 630.0)
    one = {q: np.full(centre.size, x) for q, x in
           (("contact_force_rms", 1e3), ("wheel_velocity_rms", 1e-3), ("rail_velocity_rms", 1e-4))}
    doc = Comparison(centre, one, one, one, None, {}).to_dict()
    assert doc["band_nominal"] == NOMINAL[5:19]
    for domain in ("time_domain", "frequency_domain_causal", "frequency_domain_hysteretic"):
        lv = doc["levels"][domain]
        # 1 kN = 180 dB re 1 µN, 1 mm/s = 120 dB re 1 nm/s, 0.1 mm/s = 100 dB
        assert lv["contact_force_level"] == pytest.approx([180.0] * centre.size, abs=1e-9)
        assert lv["wheel_velocity_level"] == pytest.approx([120.0] * centre.size, abs=1e-9)
        assert lv["rail_velocity_level"] == pytest.approx([100.0] * centre.size, abs=1e-9)


def test_study_rows_and_summary_carry_levels(params):
    settings = StudySettings(seed=0)
    rows = {i: evaluate(params, settings, i) for i in range(4)}
    cols = columns()
    assert "contact_force_level_31.5" in cols and "rail_velocity_level_1000" in cols
    row = dict(zip(cols, rows[0]))
    for q, ref in REF.items():
        for exact, nominal in (("31.6", "31.5"), ("158.5", "160")):
            assert row[f"{q}_level_{nominal}"] == pytest.approx(
                20 * np.log10(row[f"{q}_rms_{exact}"] / ref), rel=1e-12, abs=0)
    sm = summarise(rows)
    assert sm["band_nominal"].tolist() == NOMINAL
    lv = np.array([[r[cols.index(f"contact_force_level_{n:g}")] for n in NOMINAL]
                   for r in rows.values()])
    assert sm["contact_force_level_p50"] == pytest.approx(np.median(lv, axis=0), rel=1e-12,
                                                          abs=0)


# --- CSV and text tables -----------------------------------------------------------------

def read_csv(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], dtype=float)


def test_receptance_csv(capsys, params):
    code, out, err = run(capsys, "receptance", "--pad", "stiff", "--fmin", "10", "--fmax", "700",
                         "--n", "7", "--csv")
    assert code == 0 and err == ""
    head, data = read_csv(out)
    assert head == ["f[Hz]", "real[m/N]", "imag[m/N]", "abs[m/N]", "phase[deg]"]
    assert data.shape == (7, 5)
    alpha = rail_receptance(params, "stiff", np.linspace(10, 700, 7)).alpha
    # 10 significant digits in the CSV
    assert data[:, 1] + 1j * data[:, 2] == pytest.approx(alpha, rel=1e-9, abs=0)
    assert data[:, 3] == pytest.approx(np.abs(alpha), rel=1e-9, abs=0)
    assert data[:, 4] == pytest.approx(np.degrees(np.angle(alpha)), rel=1e-9, abs=0)


def test_frf_csv(capsys, params):
    code, out, err = run(capsys, "frf", "--pad", "soft", "--fmin", "20", "--fmax", "600",
                         "--n", "4", "--csv")
    assert code == 0 and err == ""
    head, data = read_csv(out)
    assert head[0] == "f[Hz]" and "contact_force_real[N/m]" in head
    assert "rail_displacement_imag[m/m]" in head and data.shape == (4, 10)
    h = track_frfs(params, "soft", np.linspace(20, 600, 4))
    col = {name: data[:, i] for i, name in enumerate(head)}
    got = col["wheel_displacement_real[m/m]"] + 1j * col["wheel_displacement_imag[m/m]"]
    assert got == pytest.approx(h.wheel_displacement, rel=1e-9, abs=0)


def test_spectrum_csv(capsys):
    code, out, err = run(capsys, "spectrum", "--pad", "medium", "--csv")
    assert code == 0 and err == ""
    head, data = read_csv(out)
    assert head[:2] == ["band_nominal[Hz]", "band_centre[Hz]"]
    assert "contact_force_level[dB_re_1e-6_N]" in head
    assert "wheel_velocity_level[dB_re_1e-9_m/s]" in head
    assert data[:, 0].tolist() == NOMINAL
    col = {name: data[:, i] for i, name in enumerate(head)}
    assert col["rail_velocity_level[dB_re_1e-9_m/s]"] == pytest.approx(
        20 * np.log10(col["rail_velocity_rms[m/s]"] / 1e-9), rel=1e-9, abs=0)


@pytest.mark.parametrize("argv", [
    ["receptance", "--pad", "medium", "--fmin", "10", "--fmax", "700", "--n", "5"],
    ["frf", "--pad", "medium", "--fmin", "10", "--fmax", "700", "--n", "5"],
    ["spectrum", "--pad", "medium"],
])
def test_text_tables_parse_like_the_csv(capsys, argv):
    code, text, _ = run(capsys, *argv)
    assert code == 0
    # "# ..." lines are comments (spectrum names its roughness), as for numpy.loadtxt
    lines = [ln.split() for ln in text.strip().splitlines() if not ln.startswith("#")]
    head, rows = lines[0], np.array(lines[1:], dtype=float)
    assert all(len(r) == len(head) for r in lines)
    _, csv_text, _ = run(capsys, *argv, "--csv")
    chead, cdata = read_csv(csv_text)
    for j, name in enumerate(head):  # every text column is a CSV column, to 6 digits
        assert name in chead
        assert rows[:, j] == pytest.approx(cdata[:, chead.index(name)], rel=5e-6, abs=1e-9)


def test_csv_and_json_together_are_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["spectrum", "--pad", "medium", "--csv", "--json"])
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert "--csv" in err and "not allowed" in err and len(err.strip().splitlines()) == 1
