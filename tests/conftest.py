"""Shared test settings: hypothesis profiles (``HYPOTHESIS_PROFILE=ci`` for reproducible CI runs)."""
from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "dev"))
