"""Environments a user might write, for tests/test_imported_envs.py (importable as ``byo_envs``)."""

from medoe.envs import env_config, make_env


def chainball(spawn: int = 5, n_locations: int = 11):
    """Our contract: a JaxEnv (here one of ours, made by the user's own factory)."""
    return make_env(env_config("chainball-11", {"spawn": spawn}))


class Duck:
    """Our contract without subclassing JaxEnv."""

    def __init__(self):
        inner = make_env(env_config("matrix-game"))
        self._inner = inner
        for a in ("agents", "n_actions", "obs_dim", "state_dim", "max_steps"):
            setattr(self, a, getattr(inner, a))

    def reset(self, key):
        return self._inner.reset(key)

    def step_env(self, key, state, actions):
        return self._inner.step_env(key, state, actions)

    def global_state(self, state):
        return self._inner.global_state(state)


def not_an_env():
    return object()
