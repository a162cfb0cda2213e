"""Benchmarks kept beside the code: baselines that results are measured against (issue 5 point 6)."""
