"""Sphere masses are the same bits on every CPU (reference_engine.simulation.sphere_masses).

NumPy picks its power loop by the CPU: on AVX-512 machines ``r ** 3`` differs from libm's ``pow`` by an ulp
for about 5 % of radii, and a settle of 10⁵ steps turns one such ulp into another bed.  The masses must be
libm's cubes whatever loop NumPy would have picked.
"""
import hashlib
import math
import os
import subprocess
import sys

import numpy as np

from reference_engine.simulation import make_system

RADII_SCRIPT = """
import hashlib, sys
import numpy as np
from reference_engine.simulation import make_system
rng = np.random.default_rng(20131203)
r = 0.025 * (1.0 + rng.uniform(-0.1, 0.1, 20000))
s = make_system(np.zeros((r.size, 3)), r, np.zeros((r.size, 3)), np.zeros((r.size, 3)), np.zeros(r.size, int),
                np.zeros(r.size, int), [2700.0], [[1e9]], [[4e8]], None, [[0.27]])
sys.stdout.write(hashlib.sha256(s.mass.tobytes() + s.inertia.tobytes()).hexdigest())
"""


def system(radii):
    n = radii.size
    return make_system(np.zeros((n, 3)), radii, np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n, int),
                       np.zeros(n, int), [2700.0], [[1e9]], [[4e8]], None, [[0.27]])


def test_masses_are_libm_cubes_bit_for_bit():
    rng = np.random.default_rng(20131203)
    radii = 0.025 * (1.0 + rng.uniform(-0.1, 0.1, 20000))
    s = system(radii)
    expected = np.array([4.0 / 3.0 * math.pi * math.pow(r, 3.0) * 2700.0 for r in radii.tolist()])
    assert s.mass.tobytes() == expected.tobytes()
    assert s.inertia.tobytes() == (0.4 * expected * (radii * radii)).tobytes()


def test_masses_do_not_depend_on_numpys_simd_loops():
    """The same masses with NumPy's dispatched SIMD loops switched off (only its baseline left)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    plain = {**env, "NPY_DISABLE_CPU_FEATURES": " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))}
    run = [sys.executable, "-c", RADII_SCRIPT]
    with_simd = subprocess.run(run, env=env, capture_output=True, text=True, check=True).stdout
    without = subprocess.run(run, env=plain, capture_output=True, text=True, check=True).stdout
    rng = np.random.default_rng(20131203)
    s = system(0.025 * (1.0 + rng.uniform(-0.1, 0.1, 20000)))
    assert with_simd == without == hashlib.sha256(s.mass.tobytes() + s.inertia.tobytes()).hexdigest()
