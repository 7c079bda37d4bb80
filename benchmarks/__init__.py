"""Benchmarks: each ``bench_*.py`` module has ``run(quick: bool) -> list[Ratio]``.

Every figure printed is a ratio of two timings measured in the same run (a
baseline and calib's way), so the numbers mean the same on any machine.
Benchmarks never run as tests.
"""
