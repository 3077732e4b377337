"""Readers for the real recordings in ``../shared/data`` (used by tests, fits and benchmarks)."""
