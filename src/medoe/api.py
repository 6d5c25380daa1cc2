"""Trained agents in your own code: ``medoe.load_run`` (a run of a population) and ``medoe.load_team`` (a zoo
team) give a ``Policy``.

    import jax, medoe
    policy = medoe.load_team("zoo", "left-3f2a1b9c-s0")        # or medoe.load_run("runs/x/2026...", run=2)
    env = policy.make_env()                                     # the env it was trained on (a JAX env)
    obs, state = env.reset(jax.random.PRNGKey(0))
    actions = policy.act(obs, jax.random.PRNGKey(1))            # [n_agents] int32; batched over leading axes
    episodes = policy.rollout(jax.random.PRNGKey(2), episodes=4)   # what the evaluation plays, step by step

For a host env (VMAS football's vmas backend, a PettingZoo env), ``make_env()`` is a PettingZoo ``ParallelEnv`` and
``rollout`` plays copies of it seeded from the key (``host_seed``). A policy acts as the run's evaluation does:
sampling at the evaluation temperature (``eval.temperature``, else the learned policy's: T_base for MEDoE's runs),
or greedily (``greedy=True``). ``act`` is a pure function of its inputs, so it can be ``jax.jit``-ed and
``vmap``-ped. A folder that is neither a run nor a zoo team, and weights that do not fit the config's networks, are
refused with a message saying what was expected.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .algos import FineTunePieces, eval_temperature, make_algo
from .algos.medoe import classifier_form
from .core.config import ConfigError, from_dict
from .core.records import read_population
from .core.io import flatten_named
from .envs.build import build_env
from .envs.base import batch_reset, batch_step
from .train.config import TrainConfig, load_config


class Episodes(NamedTuple):
    """``rollout``'s result for E episodes, each counted until it first ends (``alive``): what the policy saw,
    did and got at every step, and the env's state before the step. A JAX env's: jax arrays, T =
    ``env.max_steps``; a host env's: numpy arrays, T = the steps until the last episode ended, ``state`` the
    env's global state ``[E, T, state_dim]``."""
    obs: jax.Array          # [E, T, n, obs_dim]
    state: Any              # the env's state before each step, leaves [E, T, ...]
    action: jax.Array       # [E, T, n]
    reward: jax.Array       # [E, T, n]
    done: jax.Array         # [E, T] the episode ended at this step
    alive: jax.Array        # [E, T] the step belongs to the episode (at or before its first end)
    length: jax.Array       # [E] steps of each episode
    returns: jax.Array      # [E, n] each agent's return
    pictures: Any = None    # [E, T, H, W, 3] uint8: the env's own render() at each step (``env_pictures=True``)


@dataclasses.dataclass
class Policy:
    """Trained actors of every agent of one team, with the config they were trained under."""
    config: TrainConfig       # env and algo as trained (``config.env``: the env's config)
    actor_params: Any         # stacked over agents (or one network with algo.share_parameters)
    temperature: float        # the evaluation's sampling temperature
    greedy: bool
    source: str               # where it was loaded from
    agents: tuple[str, ...]

    def __post_init__(self):
        self.env = build_env(self.config)      # as medoe trains it: a JAX env, or a host env's task
        self._algo = make_algo(self.config.algo, self.env)

    @classmethod
    def untrained(cls, config: TrainConfig, seed: int = 0) -> "Policy":
        """Freshly initialised actors of ``config``'s algorithm (as a run's first update starts from), acting at
        temperature 1: to look at an env, or to test what draws it, before any training."""
        policy = cls(config, None, 1.0, False, f"untrained (seed {seed})", ())
        algo = policy._algo
        policy.actor_params = jax.jit(algo.fresh_params)(algo.split_init_key(jax.random.PRNGKey(seed)))["actor"]
        policy.agents = tuple(policy.env.agents)
        return policy

    @property
    def host(self) -> bool:
        """Whether the env is stepped from Python (VMAS football's vmas backend, a PettingZoo env) rather than in
        JAX."""
        return bool(getattr(self.env, "host", False))

    def make_env(self):
        """A fresh instance of the environment the policy was trained on: a JAX env (medoe's env contract) or,
        for a host env, a PettingZoo ``ParallelEnv`` (the vmas backend's, or the user's factory's)."""
        if not self.host:
            return build_env(self.config)
        if hasattr(self.env, "make_one"):
            return self.env.make_one()
        from .envs.football.vmas_backend import FootballParallelEnv
        return FootballParallelEnv(self.env)

    def act(self, obs: jax.Array, key: jax.Array, greedy: bool | None = None) -> jax.Array:
        """Actions ``[..., n]`` (int32) for observations ``[..., n, obs_dim]``: sampled at ``temperature``, or
        the most likely ones (``greedy``, default the policy's own setting)."""
        greedy = self.greedy if greedy is None else greedy
        return self._algo.eval_action(self.actor_params, obs, key, greedy, jnp.float32(self.temperature))

    def rollout(self, key: jax.Array, episodes: int = 1, env=None, greedy: bool | None = None,
                env_pictures: bool = False) -> Episodes:
        """``episodes`` episodes played side by side, as the evaluation plays them with ``key`` (``env``:
        another instance of the same JAX task, default ``make_env()``). A host env (VMAS football's vmas backend,
        PettingZoo) is played in ``episodes`` copies seeded from ``key`` (``host_seed``; not the training run's
        evaluation seeds, which depend on its population), stepped until every episode has ended;
        ``env_pictures`` keeps each step's picture from the env's own ``render()`` (a PettingZoo env made with
        ``render_mode="rgb_array"``)."""
        if self.host:
            return self._host_rollout(key, episodes, greedy, env_pictures)
        env = env or self.env
        k_reset, k_run = jax.random.split(key)
        obs, state = jax.jit(lambda keys: batch_reset(env, keys))(jax.random.split(k_reset, episodes))

        def step(carry, step_key):
            state, obs, alive = carry
            keys = jax.random.split(step_key, 1 + episodes)
            action = self.act(obs, keys[0], greedy)
            next_obs, next_state, reward, done, _ = batch_step(env, keys[1:], state, action)
            return (next_state, next_obs, alive & ~done), (obs, state, action, reward, done, alive)

        init = (state, obs, jnp.ones((episodes,), bool))
        _, (obs, states, action, reward, done, alive) = jax.jit(
            lambda c, ks: jax.lax.scan(step, c, ks))(init, jax.random.split(k_run, env.max_steps))
        swap = lambda x: jnp.swapaxes(x, 0, 1)                                       # noqa: E731
        alive, reward = swap(alive), swap(reward)
        return Episodes(swap(obs), jax.tree_util.tree_map(swap, states), swap(action), reward, swap(done), alive,
                        alive.sum(axis=1), jnp.sum(reward * alive[..., None], axis=1))

    def _host_rollout(self, key, episodes: int, greedy, env_pictures: bool) -> Episodes:
        """The host env's episodes: ``state`` is its global state ``[E, T, state_dim]``; every agent gets the
        team reward, as in the host evaluation."""
        task = self.env
        k_reset, k_run = jax.random.split(key)
        seed = host_seed(k_reset)
        extra = {"render_mode": "rgb_array"} if env_pictures else {}
        if env_pictures and not hasattr(task, "make_one"):
            raise ConfigError(f"env_pictures: {task.name} draws its own pictures from the global state "
                              f"(render_rgb); env_pictures is for PettingZoo envs")
        vec = task.make_vec(episodes, seed=seed, **extra)
        arrays = task.arrays("cpu")
        act = jax.jit(lambda obs, k: self.act(obs, k, greedy))
        n = task.n_agents
        alive = np.ones(episodes, bool)
        steps = {name: [] for name in Episodes._fields[:6]}
        pictures = []
        try:
            obs = arrays.numpy(vec.reset())
            for t in range(task.max_steps):
                if env_pictures:
                    pictures.append(vec.pictures())
                action = act(jnp.asarray(obs, jnp.float32), jax.random.fold_in(k_run, t))
                state = arrays.numpy(vec.state())
                out = vec.step(arrays.from_jax(action, n), auto_reset=False)
                done = arrays.numpy(out.done).astype(bool)
                reward = np.repeat(arrays.numpy(out.reward).astype(np.float32)[:, None], n, axis=1)
                for name, x in zip(steps, (obs, state, np.asarray(action), reward, done, alive.copy())):
                    steps[name].append(x)
                alive &= ~done
                if not alive.any():
                    break
                obs = arrays.numpy(out.obs)
        finally:
            if hasattr(vec, "close"):
                vec.close()
        obs, states, action, reward, done, alive = (np.stack(steps[k], axis=1) for k in steps)
        return Episodes(obs, states, action, reward, done, alive, alive.sum(axis=1),
                        np.sum(reward * alive[..., None], axis=1),
                        np.stack(pictures, axis=1) if env_pictures else None)


def host_seed(key: jax.Array) -> int:
    """The simulator seed ``rollout`` gives a host env's copies for reset key ``key`` (copy i: ``seed + i`` for
    PettingZoo; one vmas world seeded ``seed`` for football)."""
    return int(jax.random.randint(key, (), 0, 2 ** 31 - 1))


def _fit(named: dict[str, np.ndarray], prefix: str, template: Any, where: str, index=None):
    """``template``'s structure filled from flat arrays ``named`` (``prefix/<path>`` keys), taking ``[index]``
    of a leading axis when given; a missing or misshapen array is a ConfigError naming it."""
    leaves, treedef = jax.tree_util.tree_flatten(template)
    out = []
    for key, leaf in zip(flatten_named(template), leaves):
        full = f"{prefix}/{key}"
        if full not in named:
            raise ConfigError(f"{where}: no weights {full!r}; the checkpoint is not of this config's networks")
        arr = np.asarray(named[full])
        arr = arr[index] if index is not None else arr
        if arr.shape != np.shape(leaf):
            raise ConfigError(f"{where}: {full} has shape {arr.shape}, the config's network needs {np.shape(leaf)} "
                              f"(a checkpoint from another config?)")
        out.append(jnp.asarray(arr))
    return jax.tree_util.tree_unflatten(treedef, out)


def load_run(path: str | Path, run: int = 0, greedy: bool | None = None) -> Policy:
    """Run ``run`` of the population in run folder ``path`` (its ``config.yaml``, ``population.json`` and latest
    checkpoint), acting as its evaluation does."""
    from .train.checkpoints import load_checkpoint
    folder = Path(path)
    if not (folder / "config.yaml").is_file() or not (folder / "population.json").is_file():
        raise ConfigError(f"{folder}: not a run folder (expected config.yaml, population.json and checkpoints/ "
                          f"that medoe train writes); a zoo team is loaded with medoe.load_team(zoo, name)")
    cfg = load_config(folder / "config.yaml")
    runs = read_population(folder).runs
    if not 0 <= run < len(runs):
        raise ConfigError(f"run: got {run}; {folder} has runs 0 to {len(runs) - 1}")
    _, tree = load_checkpoint(folder)
    named = flatten_named(tree)       # nested dicts -> 'state/params/actor/...' keys
    env = build_env(cfg)
    modulated = any(k.startswith("state/frozen/doe/") for k in named)     # its evaluation's temperature is T_base
    algo = make_algo(cfg.algo, env, pieces=FineTunePieces(doe=classifier_form(cfg.algo.actor.kind)) if modulated
                     else None)
    template = jax.eval_shape(algo.fresh_params, algo.split_init_key(jax.random.PRNGKey(0)))["actor"]
    actor = _fit(named, "state/params/actor", template, f"{folder} run {run}", index=run)
    hp = algo.Hyper.from_config(cfg.algo, **runs[run].hyper)
    temperature = float(eval_temperature(algo, cfg.eval.temperature, hp))
    return Policy(cfg, actor, temperature, cfg.eval.greedy if greedy is None else greedy,
                  f"{folder} run {run}", tuple(env.agents))


def load_team(zoo: str | Path, name: str, greedy: bool | None = None) -> Policy:
    """A zoo team (``task/name`` or a bare name), its agents in the order of the env it was trained on, acting as
    its training run's evaluation did."""
    from . import zoo as zoo_lib
    from .algos.team import member_templates
    manifest = zoo_lib.read_manifest(zoo_lib.team_dir(zoo, name))
    if "train_config" not in manifest:
        raise ConfigError(f"zoo team {name}: its manifest has no train_config (a combined team?); load one of "
                          f"the teams it was made from")
    cfg = from_dict(TrainConfig, manifest["train_config"])
    env = build_env(cfg)
    templates = member_templates(cfg.algo, env)
    team = zoo_lib.load_team(zoo, name, {a: templates for a in env.agents})
    missing = [a for a in env.agents if a not in team.agents]
    if missing:
        raise ConfigError(f"zoo team {name}: no weights for agent(s) {', '.join(missing)} of {env.name}")
    actor = jax.tree_util.tree_map(lambda *xs: jnp.stack([jnp.asarray(x) for x in xs]),
                                   *[team.agents[a].actor for a in env.agents])
    algo = make_algo(cfg.algo, env)      # the team's own run config: its hyperparameters are in cfg.algo
    temperature = float(eval_temperature(algo, cfg.eval.temperature, algo.Hyper.from_config(cfg.algo)))
    return Policy(cfg, actor, temperature, cfg.eval.greedy if greedy is None else greedy, f"zoo team {name}",
                  tuple(env.agents))


__all__ = ["Policy", "Episodes", "load_run", "load_team", "host_seed"]
