"""Harmonic response: rail receptance (one and several wheels), damping laws in
use, wheel/rail/contact FRFs, roughness, 1/3-octave spectra, calibration
(MODEL.md 4–7, 9, 10)."""
