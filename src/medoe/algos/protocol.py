"""The ``Algorithm`` protocol: what the trainer, the steppers, the planner and the memory guard ask of a learning
algorithm, on a JAX environment and on a host-stepped one.

PPO (``ppo.PPO``: IPPO and MAPPO, with MEDoE's optional modulation) and QMIX (``qmix.QMIX``) implement it;
every caller goes through it and none tests a class or a name. An algorithm is built from its config
(``AlgorithmConfig``: a dataclass whose class says which algorithm it configures and what that algorithm
needs) and an environment by ``algos.make_algo``, and describes **one** run: its methods are pure and
jit-able, and the steppers ``vmap`` them over a population.

Two kinds of start, two types:

* ``FineTuneStart`` (``algos.medoe``): what a fine-tuning **population** starts from, every piece with a leading
  run axis (its teams' parameters, the behaviour prior, the DoE classifiers): what ``make_algo`` and
  ``check_runs`` take;
* ``RunStart``: what **one run** starts from, ``{"params", "frozen"}`` (``FineTuneStart.state_tree`` is the
  population's, one row per run): what ``init`` takes.

What an algorithm holds and does:

* ``init(key, start)``: a fresh run's state (a NamedTuple holding ``params["actor"]``, what acts, and
  ``episodes``, the running episode statistics); ``start`` is the run's ``RunStart``, or None. On a host-stepped
  environment (``env.host``) the state holds no environments: the host stepper holds them;
* ``train_step(state, hp)``: one rollout and one update of one run on a JAX environment, returning the new
  state and the update's statistics (a dict keyed by metric name);
* ``host_collector(states, hp, shapes)``: the same update of a population on a host-stepped environment, as a
  ``HostCollector`` (below; ``algos.host``): compiled acting, collecting and learning that the host stepper
  drives between the simulator's steps;
* ``evaluate(actor_params, hp, key, n_episodes, greedy, temperature)``: the returns of ``n_episodes``
  evaluation episodes, [n_episodes, n_agents];
* ``eval_action(actor_params, obs, key, greedy, temperature)``: the evaluation's actions for observations,
  what the host stepper's evaluation calls;
* the per-run hyperparameters: ``Hyper`` (a NamedTuple of arrays; a sweep over them costs nothing),
  ``hyper_paths`` (name -> dotted path inside the config), ``hyper_default(name)``, ``default_hyper()``;
* ``policy_temperature(hp)``: the temperature evaluation samples at by default;
* ``check_runs(hypers, start)``: refuse a population whose per-run hyperparameters need fine-tuning pieces
  that its ``FineTuneStart`` (or None) does not carry;
* ``update_temporaries()``: the memory one update of one run holds beyond its state (``Temporaries``), what the
  memory guard (``train.memory``) adds to the state's own bytes (``init``'s shapes);
* what the checkpoints hold is the state itself (every leaf an array: ``train.checkpoints`` saves it whole);
* capabilities: ``n_steps`` (env steps of each of the run's ``n_envs`` environments per update),
  ``steps_per_update`` (env steps per run per update) and ``matmul_free`` (the CPU planner's: tabular learners
  batch in blocks);
* ``schedule_updates``: the run length, in updates, that its programs are built for (PPO's ``anneal_lr``
  ends there), or None when they do not depend on it (``train.steppers.programs`` keys kept programs by it).

What the config class declares (class attributes and methods, so that no caller tests the algorithm's name):
``names`` (the ``algo.name`` values it configures), ``algorithm`` (the class it builds), ``hyper_paths``,
``fine_tunes`` (starts from zoo teams: ``make_algo`` refuses a ``FineTuneStart`` for one that does not),
``centralised_critic``, ``exploration_anneal_steps``, ``n_envs``; ``for_population(keep_experience)``, the config
a population trains (PPO drops its experience buffer unless the zoo keeps it); and ``check_env(env, path)``,
which refuses, in one line naming both, an environment the algorithm cannot learn on (PPO: a table on inputs
that are not one-hot), called when a training config loads (where its environment's config alone says it:
``envs.registry.declared_spaces``) and whenever the algorithm is built.
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping, NamedTuple, Protocol, TypedDict, runtime_checkable

import jax


class RunStart(TypedDict):
    """What one fine-tuning run starts from (``init``'s ``start``): its team's ``params`` (``{"actor",
    "critic"}``) and its ``frozen`` pieces (``{"prior": source actors, "doe": DoE classifiers}``, either absent).
    ``FineTuneStart.state_tree`` is the population's, every leaf with a leading run axis."""
    params: dict
    frozen: dict


class Temporaries(NamedTuple):
    """What one update of one run holds beyond its state (``Algorithm.update_temporaries``): the bytes of its
    arrays (a rollout's window, sampled episodes), and the hidden units' activations alive at once (units x
    samples; the memory guard prices each at ``train.memory.ACTIVATION_BYTES``)."""
    array_bytes: int
    activations: int


class HostShapes(NamedTuple):
    """A population on a host-stepped environment: ``runs`` runs x ``envs`` environments of ``agents`` agents,
    each observing ``obs_dim`` features, the global state ``state_dim`` features."""
    runs: int
    envs: int
    agents: int
    obs_dim: int
    state_dim: int


class HostStep(NamedTuple):
    """One step of a population's host-stepped environments, as JAX arrays (P runs, E environments each):
    what every environment saw and did, and what came back. Fields the collector does not read
    (``HostCollector.reads_state``, ``reads_final``) are None."""
    obs: jax.Array                # [P, E, n, obs_dim] the observations acted on
    state: Any                    # [P, E, state_dim] the global state before the step, or None
    action: jax.Array             # [P, E, n]
    flags: jax.Array              # [3, P, E] float32: the team reward, done (0/1), terminated (0/1)
    final_obs: Any                # [P, E, n, obs_dim] an ended episode's final observation (else the next), or None
    final_state: Any              # [P, E, state_dim] its global state, or None


@runtime_checkable
class HostCollector(Protocol):
    """One population's updates on a host-stepped environment (``Algorithm.host_collector``; ``algos.host``): its
    acting, collecting and learning, compiled for the population, which the host stepper drives::

        rollout = collector.begin(states)
        for t in range(algo.n_steps):
            action = collector.act(states, hp, rollout, obs, t)
            ...                                            # the simulator steps
            collector.observe(rollout, HostStep(obs, state, action, flags, final_obs, final_state))
        states, stats = collector.learn(states, hp, rollout, last_obs, last_state)

    ``rollout`` is the update's collection so far (the collector's own object: ``act`` and ``observe`` add to
    it); ``states`` the population's state (``init``'s, with a leading run axis)."""

    stat_names: list[str]     # an update's statistics (``learn``'s dict), sorted
    reads_state: bool         # its steps' global states (``HostStep.state``; ``learn``'s ``last_state``)
    reads_final: bool         # its steps' final observations and states (``HostStep.final_obs``, ``final_state``)

    def begin(self, states) -> Any:
        """An update's empty collection (its rollout keys, its buffers)."""

    def act(self, states, hp, rollout, obs, t: int) -> jax.Array:
        """The actions [P, E, n] of step ``t`` of the update for observations ``obs`` [P, E, n, obs_dim]."""

    def observe(self, rollout, step: HostStep) -> None:
        """Add the step to the update's collection (a window of steps; or each run's replay buffer)."""

    def learn(self, states, hp, rollout, last_obs, last_state) -> tuple[Any, dict]:
        """The update of every run from what was collected (``last_obs``, ``last_state``: the observations and
        global state after its last step): the new states and the update's statistics [P]."""

    def restore(self, state) -> Any:
        """A checkpoint's state (numpy) once every environment starts a fresh episode (the simulator is not
        checkpointed): the running episode statistics, and what else held episodes in progress, cleared."""

    def describe(self, states) -> str:
        """What ``HostStepper.describe`` adds about the runs' state (e.g. the replay ring's size), or ""."""


@runtime_checkable
class AlgorithmConfig(Protocol):
    """An ``algo:`` section's dataclass (``ppo.PPOConfig``, ``qmix.QMIXConfig``)."""

    names: ClassVar[tuple[str, ...]]
    algorithm: ClassVar[type]
    hyper_paths: ClassVar[Mapping[str, str]]
    fine_tunes: ClassVar[bool]
    name: str
    n_envs: int

    @property
    def centralised_critic(self) -> bool: ...

    @property
    def exploration_anneal_steps(self) -> int | None: ...

    def for_population(self, keep_experience: bool) -> "AlgorithmConfig": ...

    def check_env(self, env, path: str = "algo") -> None:
        """Refuse an environment (anything with its ``name``, ``one_hot_obs`` and ``one_hot_state``: a built one,
        or ``envs.registry.declared_spaces``) the algorithm cannot learn on, in one line naming both."""


@runtime_checkable
class Algorithm(Protocol):
    """One run of a learning algorithm on one environment (``ppo.PPO``, ``qmix.QMIX``)."""

    cfg: Any
    Hyper: type
    hyper_paths: Mapping[str, str]
    n_steps: int
    steps_per_update: int
    matmul_free: bool
    schedule_updates: int | None

    def init(self, key, start: RunStart | None = None) -> Any: ...

    def train_step(self, state, hp) -> tuple[Any, dict]: ...

    def host_collector(self, states, hp, shapes: HostShapes) -> HostCollector: ...

    def evaluate(self, actor_params, hp, key, n_episodes: int, greedy: bool, temperature) -> Any: ...

    def eval_action(self, actor_params, obs, key, greedy: bool, temperature) -> Any: ...

    def hyper_default(self, name: str) -> float: ...

    def default_hyper(self) -> Any: ...

    def policy_temperature(self, hp) -> Any: ...

    def check_runs(self, hypers: list[Mapping[str, float]], start) -> None:
        """``start``: the population's ``FineTuneStart``, or None."""

    def update_temporaries(self) -> Temporaries: ...


__all__ = ["Algorithm", "AlgorithmConfig", "HostCollector", "HostShapes", "HostStep", "RunStart", "Temporaries"]
