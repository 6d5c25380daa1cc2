"""Whole studies and measurements: ``reproduce``, ``identify`` (Chainball's drills), ``tune``, the benches
(``bench``, ``bench_overcooked``, ``bench_football``), time estimates (``estimate``) and FLOP counts
(``flops``). The top layer below ``cli``."""
