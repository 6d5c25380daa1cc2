"""VMAS football (paper section 6 and appendix E): the 4v4 target and its attack and defence drills.

* ``config``: ``FootballConfig`` (the presets register here) and ``FootballTask``, what both backends share
  (agents, spaces, observation layouts, spawn boxes, the picture of the pitch);
* ``physics``: vmas 1.2.11's physics with the fork's settings, in JAX;
* ``ai``: the fork's heuristic AI for red, in JAX;
* ``env``: ``FootballEnv``, the ``jax`` backend (a ``JaxEnv``: reset, step, observations, reward);
* ``vmas_task`` and ``vmas_backend``: the ``vmas`` backend (PyPI vmas 1.5.2 in torch on the host; the
  ``vmas`` extra), imported only when that backend's simulator is made.
"""

from .config import BACKENDS, FootballConfig, FootballTask  # noqa: F401  (registers the presets)
