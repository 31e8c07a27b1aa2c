"""Benchmarks (not timed tests): each bench_*.py module has run() -> list[dict]."""
