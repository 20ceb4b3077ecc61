"""Validation: builds scenes, runs them on engines, compares results with theory, the paper and each other."""
