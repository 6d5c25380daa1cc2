"""Training populations of runs: a run's config and the loop (``runner``), the host-stepped loop
(``host_runner``), which of the two trains a config (``trainers``), and sweep grammar (``search``). Above
``core``, ``envs``, ``algos`` and ``zoo``; below ``curriculum``."""
