"""Controller layer: the interface, the baseline, the NMPC and the PCE-SNMPC with its solver."""
