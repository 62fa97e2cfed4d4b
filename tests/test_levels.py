"""Band labels and levels (docs/model.md (10.1), (10.2)) against the standards' own tables."""
import numpy as np

from railtrack.frequency.spectra import level_db, nominal_band, third_octave_bands

# IEC 61260-1 Table E.1 nominal midband frequencies, 10 Hz - 10 kHz, written out
IEC_NOMINAL = [10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80, 100, 125, 160, 200, 250, 315, 400,
               500, 630, 800, 1000, 1250, 1600, 2000, 2500, 3150, 4000, 5000, 6300, 8000, 10000]


def test_nominal_labels_are_the_iec_table():
    centre, _, _ = third_octave_bands(10.0, 10000.0)
    assert nominal_band(centre).tolist() == IEC_NOMINAL
    # and each label is within 2 % of its exact centre, as the standard allows
    assert np.max(np.abs(np.array(IEC_NOMINAL) / centre - 1)) < 0.02


def test_levels_use_the_iso_1683_references():
    # 1 mm/s rms is 120 dB re 1 nm/s; 1 kN rms is 180 dB re 1 µN
    assert level_db(1e-3, "rail_velocity_rms") == 120.0
    assert level_db(1e-3, "wheel_velocity_rms") == 120.0
    assert level_db(1e3, "contact_force_rms") == 180.0
    assert abs(level_db(2e-6, "roughness_rms") - 20 * np.log10(2)) < 1e-12
