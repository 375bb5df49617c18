"""Benchmarks: each ``benchmarks/bench_<name>.py`` exposes ``run()``; ``make bench`` runs them."""
