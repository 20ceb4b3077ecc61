"""numpy-hertz: a small third-party DEM engine for dragbench — frictionless Hertz spheres in plain NumPy.

Registered as ``numpy-hertz`` through the ``dragbench.engines`` entry point (see README.md).
"""
from .engine import NumpyHertzEngine

__version__ = "0.1.0"
__all__ = ["NumpyHertzEngine", "__version__"]
