"""Builders the tests share (importable because pytest puts tests/ on the path)."""

__all__ = ["benchmarks", "synthetic", "world"]
