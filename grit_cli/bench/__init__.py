"""Throughput measurements (`grit bench`): kept apart from the tests, reported in BENCHMARKS.md."""
