"""The intruder-drag experiment (Hilton & Tordesillas 2013): presets, bed, measurements, sweeps, analysis, report."""
