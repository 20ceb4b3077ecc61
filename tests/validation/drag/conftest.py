"""Shared fixtures: one settled ci-tiny bed per test session (a few seconds on the reference engine)."""
import pytest

from validation.drag.bed import prepare_bed
from validation.drag.presets import preset


@pytest.fixture(scope="session")
def tiny_cache(tmp_path_factory):
    """A bed cache holding the settled ci-tiny bed (θ = 15°)."""
    cache = tmp_path_factory.mktemp("drag-cache")
    prepare_bed(preset("ci-tiny"), cache)
    return cache
