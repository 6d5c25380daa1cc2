"""Environments by import path: ``env: {id: "mypkg.tasks:make_target", n_agents: 4}``.

The id is ``module:callable`` (any importable callable that returns an environment); every other key of the
section is a keyword argument of the callable, checked against its signature (unknown and missing
arguments, and values that do not fit an ``int`` / ``float`` / ``bool`` / ``str`` annotation, are refused
naming ``env.<argument>``). The config records the id and the arguments as written, so zoo manifests and
``config.yaml`` rebuild the same environment.

Two keys are medoe's own, not arguments of the callable:

* ``episode_limit`` (a positive int): the episode length for an environment that keeps it under a name medoe
  does not read (a PettingZoo env with a ``length`` field, say), or a cap on a JaxMARL env's own episodes.
  It is passed on to the callable only where the callable names an ``episode_limit`` argument itself.
* ``shaping`` (``{key: shaped_reward, anneal_steps: 2.5e6}``): train on the task's reward plus the env's
  ``info[key]`` (per agent) times a coefficient annealed linearly from 1 to 0 over ``anneal_steps`` env steps
  of a run, as JaxMARL's Overcooked baselines do. Returns, evaluations and the zoo always count the task's
  reward alone; the training log shows the coefficient and the shaped reward separately.

What the callable returns is recognised by its interface:

1. **our contract** (``medoe.envs.base.JaxEnv``: ``agents``, ``n_actions``, ``obs_dim``, ``state_dim``,
   ``max_steps``, ``reset(key)``, ``step_env(key, state, actions)``, ``global_state(state)``): used as it is,
   trained by the JAX-native loop (``vmap``-ped over environments and runs, compiled);
2. **a JaxMARL ``MultiAgentEnv``** (``reset(key) -> (obs dict, state)``, ``step_env(key, state, actions dict)
   -> (obs, state, rewards, dones, infos)``, ``observation_space(agent)``, ``action_space(agent)``): wrapped
   by ``JaxMarlEnv`` into our contract with no host round trip, so it trains inside the compiled loop too;
3. **a PettingZoo ``ParallelEnv``**: the callable is then a factory of copies, stepped on the host like VMAS
   football's vmas backend (``envs/pettingzoo_host.py``; ``trainers.is_host_config`` picks the host loop).

Anything else is refused with what was expected.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from ..core.config import ConfigError, config_hash, convert, param
from .base import JaxEnv
from .spec import EnvConfig, register, register_ids

_SIMPLE = (int, float, bool, str)


@dataclasses.dataclass
class ShapingConfig:
    """Reward shaping from the env's info (``env.shaping``)."""
    key: str = param("shaped_reward", doc="the info entry holding each agent's shaped reward")
    anneal_steps: float = param(2.5e6, ge=0, doc="env steps of a run over which the shaping coefficient falls "
                                                 "linearly from 1 to 0 (0 = no shaping at all)")

    def coefficient(self, steps):
        """The shaping coefficient after ``steps`` env steps of a run: max(0, 1 - steps / anneal_steps)."""
        if self.anneal_steps == 0:
            return 0.0 * steps
        return jnp.maximum(0.0, 1.0 - steps / self.anneal_steps)


@dataclasses.dataclass
class ImportedEnvConfig(EnvConfig):
    """An environment made by an importable callable: ``id`` is ``module:callable``, ``kwargs`` its keyword
    arguments (written beside ``id`` in the config)."""
    id: str = "module:callable"
    kwargs: dict[str, Any] = param({}, doc="keyword arguments of the callable")
    episode_limit: int | None = param(None, doc="medoe's own key, not passed to the callable (unless it names "
                                                "an episode_limit argument): the episode length, for an env "
                                                "that keeps it under another name, or a cap on a JaxMARL env's "
                                                "own episodes")
    shaping: ShapingConfig | None = param(None, doc="medoe's own key: train on the env's shaped reward from its "
                                                    "info too, annealed (JaxMARL envs)")

    def _config_to_dict(self) -> dict:
        limit = {} if self.episode_limit is None else {"episode_limit": self.episode_limit}
        shaping = {} if self.shaping is None else {"shaping": dataclasses.asdict(self.shaping)}
        return {"id": self.id, **self.kwargs, **limit, **shaping}


def _episode_limit(value, path: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{path}.episode_limit: got {value!r}; expected a positive integer (the episode length "
                          f"in steps), or no episode_limit to read the env's own")
    return int(value)


def resolve(env_id: str, path: str = "env") -> Callable:
    module_name, _, attr = env_id.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"{path}.id: got {env_id!r}; expected 'module:callable', e.g. 'mypkg.tasks:make_target'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as err:
        raise ConfigError(f"{path}.id: cannot import module {module_name!r} ({err}); is it installed, or on "
                          f"PYTHONPATH?") from None
    target = module
    for part in attr.split("."):
        if not hasattr(target, part):
            names = ", ".join(n for n in dir(module) if not n.startswith("_"))
            raise ConfigError(f"{path}.id: module {module_name!r} has no {attr!r}; it has: {names}")
        target = getattr(target, part)
    if not callable(target):
        raise ConfigError(f"{path}.id: {env_id!r} is not callable; expected a function or class that returns an "
                          f"environment")
    return target


def call(env_id: str, kwargs: dict):
    """The user's callable ``env_id`` called with ``kwargs``; an exception it raises becomes one line of ours
    that names the factory, the arguments and where in the user's code it was raised."""
    fn = resolve(env_id)
    try:
        return fn(**kwargs)
    except Exception as err:          # noqa: BLE001  (whatever the user's code raises)
        import traceback
        where = traceback.extract_tb(err.__traceback__)[-1]
        raise ConfigError(f"env.id {env_id!r}: the factory raised {type(err).__name__}: {err} (at {where.filename}:"
                          f"{where.lineno}, called with {kwargs or 'no arguments'})") from err


def config_from(data: dict, path: str) -> ImportedEnvConfig:
    """The config of an import-path section, its arguments checked against the callable's signature."""
    env_id = data["id"]
    kwargs = {k: v for k, v in data.items() if k != "id"}
    limit = _episode_limit(kwargs.pop("episode_limit", None), path)     # medoe's keys, not the callable's
    shaping = kwargs.pop("shaping", None)
    if shaping is not None:
        from ..core.config import from_dict
        shaping = from_dict(ShapingConfig, shaping, f"{path}.shaping")
    if set(kwargs) == {"kwargs"} and isinstance(kwargs["kwargs"], dict):
        kwargs = dict(kwargs["kwargs"])              # the dataclass's own form
    fn = resolve(env_id, path)
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return ImportedEnvConfig(id=env_id, kwargs=kwargs, episode_limit=limit, shaping=shaping)
    params = sig.parameters
    takes_any = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())
    named = {n: p for n, p in params.items() if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                            inspect.Parameter.KEYWORD_ONLY)}
    if limit is not None and "episode_limit" in named:
        kwargs["episode_limit"] = limit              # the callable's own argument of that name gets it too
    for key in kwargs:
        if key not in named and not takes_any:
            raise ConfigError(f"{path}.{key}: not an argument of {env_id}; it takes: "
                              f"{', '.join(named) or '(no arguments)'}")
    for name, p in named.items():
        if p.default is inspect.Parameter.empty and name not in kwargs:
            raise ConfigError(f"{path}.{name}: missing; {env_id} requires it")
    hints = {}
    try:
        hints = inspect.get_annotations(fn, eval_str=True) if not inspect.isclass(fn) else \
            inspect.get_annotations(fn.__init__, eval_str=True)
    except Exception:              # noqa: BLE001 - annotations we cannot evaluate are not checked
        hints = {}
    checked = {}
    for key, value in kwargs.items():
        tp = hints.get(key)
        checked[key] = convert(tp, value, f"{path}.{key}") if tp in _SIMPLE else value
    return ImportedEnvConfig(id=env_id, kwargs=checked, episode_limit=limit, shaping=shaping)


def make(cfg: ImportedEnvConfig):
    """A JAX environment from the callable (``make_env`` gives a PettingZoo ``ParallelEnv``'s factory its host
    task, ``envs.host.task_of``, before it comes here)."""
    return adapt(call(cfg.id, cfg.kwargs), cfg.id, cfg.episode_limit, cfg.shaping)


def _is_parallel_env(obj) -> bool:
    try:
        from pettingzoo.utils.env import ParallelEnv
    except ImportError:
        return False
    return isinstance(obj, ParallelEnv)


_KINDS: dict[str, bool] = {}


def returns_parallel_env(cfg: ImportedEnvConfig) -> bool:
    """Whether ``cfg``'s callable makes a PettingZoo ParallelEnv (then the host loop trains it); asked once
    per id and arguments."""
    key = config_hash(cfg)
    if key not in _KINDS:
        obj = call(cfg.id, cfg.kwargs)
        _KINDS[key] = _is_parallel_env(obj)
        if _KINDS[key] and hasattr(obj, "close"):
            obj.close()
    return _KINDS[key]


_CONTRACT = ("agents", "n_actions", "obs_dim", "state_dim", "max_steps", "reset", "step_env", "global_state")


def adapt(obj: Any, name: str, episode_limit: int | None = None, shaping: ShapingConfig | None = None) -> JaxEnv:
    """Our contract for ``obj``: itself, or a wrapper (JaxMARL); else a ConfigError saying what was expected.
    ``episode_limit`` (``env.episode_limit``) caps the JaxMARL wrapper's episodes; our contract declares
    ``max_steps`` itself, so there it must agree. ``shaping`` (``env.shaping``) needs the env's info: JaxMARL."""
    if isinstance(obj, JaxEnv) or all(hasattr(obj, a) for a in _CONTRACT):
        if episode_limit is not None and episode_limit != int(obj.max_steps):
            raise ConfigError(f"env.episode_limit: got {episode_limit}; {name} declares max_steps {obj.max_steps} "
                              f"itself (medoe's contract); leave episode_limit out or give {obj.max_steps}")
        if shaping is not None:
            raise ConfigError(f"env.shaping: {name} has medoe's contract, whose step_env has no info to read a "
                              f"shaped reward from; expected a JaxMARL MultiAgentEnv (or return the shaped reward "
                              f"as step_env's sixth element and set the env's `shaping` attribute yourself)")
        return obj if isinstance(obj, JaxEnv) else ContractEnv(obj, name)
    if all(hasattr(obj, a) for a in ("agents", "reset", "step_env", "observation_space", "action_space")):
        return JaxMarlEnv(obj, name, episode_limit, shaping)
    kind = type(obj).__module__ + "." + type(obj).__qualname__
    raise ConfigError(f"env.id: {name} returned a {kind}; expected an environment with medoe's contract "
                      f"({', '.join(_CONTRACT)}), a JaxMARL MultiAgentEnv or a PettingZoo ParallelEnv")


class ContractEnv(JaxEnv):
    """An object with our contract that does not subclass ``JaxEnv``: ``step`` (auto-reset) comes from here."""

    def __init__(self, inner, name: str):
        self.inner = inner
        self.name = getattr(inner, "name", name)
        for attr in ("agents", "n_actions", "obs_dim", "state_dim", "max_steps"):
            setattr(self, attr, getattr(inner, attr))
        self.agents = tuple(self.agents)
        for attr in ("one_hot_obs", "one_hot_state", "obs_is_state", "random_reset", "obs_low", "obs_high"):
            if hasattr(inner, attr):
                setattr(self, attr, getattr(inner, attr))

    def reset(self, key):
        return self.inner.reset(key)

    def step_env(self, key, state, actions):
        return self.inner.step_env(key, state, actions)

    def global_state(self, state):
        return self.inner.global_state(state)

    def return_bounds(self):
        fn = getattr(self.inner, "return_bounds", None)
        return fn() if fn is not None else None


def _flat_size(space) -> int:
    shape = getattr(space, "shape", None)
    if shape is None:
        raise ConfigError(f"env.id: observation space {space!r} has no shape; expected a Box")
    return int(np.prod(shape)) if len(shape) else 1


def agent_spaces(env, agents, name: str) -> tuple[list[int], int]:
    """(each agent's flattened observation size, the one action count) of an env with PettingZoo-style
    ``observation_space(agent)`` / ``action_space(agent)``; refuses non-discrete or differing action spaces."""
    sizes = [_flat_size(env.observation_space(a)) for a in agents]
    n_actions = []
    for a in agents:
        space = env.action_space(a)
        if not hasattr(space, "n"):
            raise ConfigError(f"env.id: {name}: agent {a}'s action space is {space!r}; medoe's learners act "
                              f"in discrete spaces (Discrete(n))")
        n_actions.append(int(space.n))
    if len(set(n_actions)) != 1:
        raise ConfigError(f"env.id: {name}: the agents' action spaces differ "
                          f"({dict(zip(agents, n_actions))}); medoe needs one Discrete(n) for all")
    return sizes, n_actions[0]


class JaxMarlEnv(JaxEnv):
    """A JaxMARL ``MultiAgentEnv`` in our contract, every step a pure JAX function (no host round trip).

    * agents: the env's ``agents``, in order; actions ``[n]`` int32 go to it as ``{agent: action}``;
    * observations: each agent's, flattened, zero-padded at the end to the largest agent's size
      (``padded_obs`` names the agents that are padded);
    * the global state (MAPPO's critic, QMIX's mixer): the agents' observations, concatenated;
    * rewards: per agent (the team return is their sum, as for our environments);
    * episode end: where the env's own loop ends it, ``dones["__all__"]`` (so JaxMARL's MPE, which reports
      done once its step counter reaches ``max_steps``, gives ``max_steps + 1`` = 26 transitions, as in
      JaxMARL's baselines; Overcooked 400). An end at or past the env's ``max_steps`` is a time limit
      (truncated), an earlier one a termination. ``env.episode_limit`` caps episodes shorter still. The
      declared ``max_steps`` (how long an evaluation plays at most) is ``episode_limit``, else the env's
      ``max_steps + 1``: episodes are counted until they first end, so a bound one step long costs nothing;
    * shaping (``env.shaping``): ``info[key]`` per agent is returned as ``step_env``'s sixth element.
    """

    def __init__(self, inner, name: str, episode_limit: int | None = None, shaping: ShapingConfig | None = None):
        self.inner = inner
        self.name = getattr(inner, "name", name)
        self.agents = tuple(inner.agents)
        sizes, self.n_actions = agent_spaces(inner, self.agents, name)
        self.obs_dim = max(sizes)
        self._sizes = sizes
        self.padded_obs = [a for a, s in zip(self.agents, sizes) if s < self.obs_dim]
        self.state_dim = self.obs_dim * len(self.agents)
        own = getattr(inner, "max_steps", None) or getattr(inner, "max_cycles", None)
        if own is None and episode_limit is None:
            raise ConfigError(f"env.id: {name} has no max_steps or max_cycles; medoe needs an episode limit: "
                              f"give it as env.episode_limit (a positive int, not passed to the env)")
        #: the env's own step count at which its episodes reach their time limit (None: it has none)
        self.time_limit = None if own is None else int(own)
        self.episode_limit = episode_limit
        self.max_steps = int(episode_limit) if episode_limit is not None else int(own) + 1
        self.shaping = shaping

    def _stack(self, obs: dict) -> jax.Array:
        rows = [jnp.pad(jnp.ravel(obs[a]).astype(jnp.float32), (0, self.obs_dim - s))
                for a, s in zip(self.agents, self._sizes)]
        return jnp.stack(rows)

    def reset(self, key):
        obs, state = self.inner.reset(key)
        stacked = self._stack(obs)
        return stacked, (state, stacked, jnp.int32(0))

    def step_env(self, key, state, actions):
        inner_state, _, t = state
        acts = {a: actions[i] for i, a in enumerate(self.agents)}
        obs, new_state, rewards, dones, info = self.inner.step_env(key, inner_state, acts)
        stacked = self._stack(obs)
        reward = jnp.stack([jnp.asarray(rewards[a], jnp.float32) for a in self.agents])
        ended = jnp.asarray(dones["__all__"], bool)
        capped = (t + 1 >= self.episode_limit) if self.episode_limit is not None else jnp.bool_(False)
        at_limit = (t + 1 >= self.time_limit) if self.time_limit is not None else jnp.bool_(False)
        truncated = capped | (ended & at_limit)
        terminated = ended & ~truncated
        out = (stacked, (new_state, stacked, t + 1), reward, terminated, truncated)
        if self.shaping is None:
            return out
        if self.shaping.key not in info:
            raise ConfigError(f"env.shaping.key: got {self.shaping.key!r}; {self.name}'s info has "
                              f"{', '.join(map(repr, info)) or 'no entries'}")
        shaped = info[self.shaping.key]
        shaped = jnp.stack([jnp.asarray(shaped[a], jnp.float32) for a in self.agents]) if isinstance(shaped, dict) \
            else jnp.broadcast_to(jnp.asarray(shaped, jnp.float32), (len(self.agents),))
        return (*out, shaped)

    def global_state(self, state):
        return state[1].reshape(-1)

    def describe(self) -> dict:
        facts = {"wrapped": f"JaxMARL {type(self.inner).__name__}",
                 "observation sizes": dict(zip(self.agents, self._sizes)),
                 "episode end": (f"the env's own done (its max_steps {self.time_limit})" if self.episode_limit is None
                                 else f"the env's own done, capped at {self.episode_limit} steps")}
        if self.shaping is not None:
            facts["reward shaping"] = (f"info[{self.shaping.key!r}], coefficient 1 -> 0 over "
                                       f"{self.shaping.anneal_steps:,.0f} steps")
        if self.padded_obs:
            facts["zero-padded observations"] = ", ".join(self.padded_obs)
        return facts


register("module:callable", ImportedEnvConfig, make, {}, "any importable callable returning an environment "
         "(our contract, a JaxMARL MultiAgentEnv, a PettingZoo ParallelEnv): env: {id: 'mypkg.tasks:make', ...}")

register_ids(lambda env_id: ":" in env_id, config_from)        # module:callable ids
