"""Training populations of runs: a run's config and its population (``config``), sweep grammar (``search``), devices
and batching (``devices``), the one training loop (``loop.PopulationTrainer``) over a stepper (``steppers``:
compiled for JAX environments, VMAS football included; host-stepped for football's vmas backend and PettingZoo), and
which stepper trains a config (``trainers``). Above ``core``, ``envs``, ``algos`` and ``zoo``; below
``curriculum``."""
