"""Benchmark scripts (accuracy, cost, env speed); run as ``python -m benchmarks.NAME``."""
