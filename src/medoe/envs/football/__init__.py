"""VMAS football (paper section 6 and appendix E): the 4v4 target and its attack and defence drills.

* ``config``: ``FootballConfig`` (the presets register here) and ``FootballTask``, what both backends share
  (agents, spaces, observation layouts, spawn boxes, the picture of the pitch);
* ``physics``: vmas 1.2.11's physics with the fork's settings, in JAX;
* ``ai``: the fork's heuristic AI for red, in JAX;
* ``env``: ``FootballEnv``, the ``jax`` backend (a ``JaxEnv``: reset, step, observations, reward);
* ``vmas_task`` and ``vmas_backend``: the ``vmas`` backend (PyPI vmas 1.5.2 in torch on the host; the
  ``vmas`` extra), imported only when that backend's simulator is made.
"""

from ..spec import register
from .config import _ATTACK, _DEFENCE, BACKENDS, FootballConfig, FootballTask  # noqa: F401  (the names users import)
from .env import FootballEnv


def make_football(cfg: FootballConfig):
    """The jax backend's environment (the vmas backend's task is made by ``envs.host.task_of``)."""
    return FootballEnv(cfg)


register("football", FootballConfig, make_football, {},
         "VMAS football target: LB, RB, LF, RF vs 4 AI (the fork's), 2x1 pitch, +-1 per goal, 1024 steps")
register("football-attack", FootballConfig, make_football, _ATTACK,
         "VMAS football attack drill: LF, RF vs 2 AI defenders, ball at blue's feet, ends when it enters blue's half")
register("football-defence", FootballConfig, make_football, _DEFENCE,
         "VMAS football defence drill: LB, RB vs 2 AI attackers in blue's half, ends when the ball is cleared")
