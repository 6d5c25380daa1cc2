"""The ``Algorithm`` protocol: what the trainer, the steppers and the planner ask of a learning algorithm.

PPO (``ppo.PPO``: IPPO and MAPPO, with MEDoE's optional modulation) and QMIX (``qmix.QMIX``) implement it;
every caller goes through it and none tests a class or a name. An algorithm is built from its config
(``AlgorithmConfig``: a dataclass whose class says which algorithm it configures and what that algorithm
needs) and an environment, and describes **one** run: its methods are pure and jit-able, and the steppers
``vmap`` them over a population.

What an algorithm holds and does:

* ``init(key, start)``: a fresh run's state (a NamedTuple holding ``params["actor"]``, what acts, and
  ``episodes``, the running episode statistics); ``start`` is a fine-tuning run's initial pieces, or None.
  On a host-stepped environment (``env.host``) the state holds no environments: the host stepper holds them;
* ``train_step(state, hp)``: one rollout and one update of one run on a JAX environment, returning the new
  state and the update's statistics (a dict keyed by metric name);
* ``evaluate(actor_params, hp, key, n_episodes, greedy, temperature)``: the returns of ``n_episodes``
  evaluation episodes, [n_episodes, n_agents];
* ``eval_action(actor_params, obs, key, greedy, temperature)``: the evaluation's actions for observations,
  what the host stepper's evaluation calls;
* the per-run hyperparameters: ``Hyper`` (a NamedTuple of arrays; a sweep over them costs nothing),
  ``hyper_paths`` (name -> dotted path inside the config), ``hyper_default(name)``, ``default_hyper()``;
* ``policy_temperature(hp)``: the temperature evaluation samples at by default;
* ``check_runs(hypers, start)``: refuse a population whose per-run hyperparameters need fine-tuning pieces
  that ``start`` does not carry;
* what the checkpoints hold is the state itself (every leaf an array: ``train.checkpoints`` saves it whole);
* capabilities: ``steps_per_update`` (env steps per run per update) and ``matmul_free`` (the CPU planner's:
  tabular learners batch in blocks);
* ``schedule_updates``: the run length, in updates, that its programs are built for (PPO's ``anneal_lr``
  ends there), or None when they do not depend on it (``train.steppers.programs`` keys kept programs by it).

What the config class declares (class attributes, so that no caller tests the algorithm's name):
``names`` (the ``algo.name`` values it configures), ``algorithm`` (the class it builds), ``hyper_paths``,
``replay`` (an episode replay buffer: the host stepper of replay learners), ``fine_tunes`` (starts from zoo
teams), ``centralised_critic`` and ``exploration_anneal_steps``; and ``for_population(keep_experience)``,
the config a population trains (PPO drops its experience buffer unless the zoo keeps it).
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping, Protocol, runtime_checkable


@runtime_checkable
class AlgorithmConfig(Protocol):
    """An ``algo:`` section's dataclass (``ppo.PPOConfig``, ``qmix.QMIXConfig``)."""

    names: ClassVar[tuple[str, ...]]
    algorithm: ClassVar[type]
    hyper_paths: ClassVar[Mapping[str, str]]
    replay: ClassVar[bool]
    fine_tunes: ClassVar[bool]
    name: str

    @property
    def centralised_critic(self) -> bool: ...

    @property
    def exploration_anneal_steps(self) -> int | None: ...

    def for_population(self, keep_experience: bool) -> "AlgorithmConfig": ...


@runtime_checkable
class Algorithm(Protocol):
    """One run of a learning algorithm on one environment (``ppo.PPO``, ``qmix.QMIX``)."""

    cfg: Any
    Hyper: type
    hyper_paths: Mapping[str, str]
    steps_per_update: int
    matmul_free: bool
    schedule_updates: int | None

    def init(self, key, start: dict | None = None) -> Any: ...

    def train_step(self, state, hp) -> tuple[Any, dict]: ...

    def evaluate(self, actor_params, hp, key, n_episodes: int, greedy: bool, temperature) -> Any: ...

    def eval_action(self, actor_params, obs, key, greedy: bool, temperature) -> Any: ...

    def hyper_default(self, name: str) -> float: ...

    def default_hyper(self) -> Any: ...

    def policy_temperature(self, hp) -> Any: ...

    def check_runs(self, hypers: list[Mapping[str, float]], start) -> None: ...


__all__ = ["Algorithm", "AlgorithmConfig"]
