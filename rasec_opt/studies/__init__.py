"""Comparison studies above the benchmark: the paper's tables, the constrained front, quality.

Each study builds its episodes with :class:`rasec_opt.bench.EpisodeBatch` and
reports paired statistics; none of the core layers import from here.
"""
