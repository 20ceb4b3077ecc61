"""dragbench's reference Hertz–Mindlin DEM engine: plain arrays in, arrays out (no Scene import here)."""
