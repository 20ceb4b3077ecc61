"""Validation: builds scenes, runs them on engines, compares results with theory, the paper and each other."""
from __future__ import annotations


def version() -> str:
    """The installed dragbench's version (its package metadata, looked up when asked: the scan is not free),
    or ``"unknown (not installed)"`` in a source tree that was never installed.  ``dragbench --version`` and
    the provenance of baselines (validation/compare/baseline.py) both read it here."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        return package_version("dragbench")
    except PackageNotFoundError:
        return "unknown (not installed)"
