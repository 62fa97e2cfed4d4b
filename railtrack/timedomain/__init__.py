"""Time domain: roughness excitation, coupling step maps, the FMI co-simulation
harness (one and several wheels) and the time/frequency comparison."""
