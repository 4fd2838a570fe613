"""Benchmark figures, one module per area; scripts/benchmark.py runs them all."""
