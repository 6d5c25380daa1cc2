"""JaxMARL environments by name, for configs that reach them by import path (``env: {id: ...}``).

``jaxmarl:make`` itself works for most (``env: {id: "jaxmarl:make", env_id: MPE_simple_spread_v3}``);
Overcooked wants its layout as an object, so ``overcooked`` here takes the layout's name.
"""

from __future__ import annotations


def overcooked(layout: str = "cramped_room", max_steps: int = 400):
    """JaxMARL's Overcooked on the named layout (``jaxmarl.environments.overcooked.overcooked_layouts``: e.g.
    cramped_room, asymm_advantages, coord_ring, forced_coord, counter_circuit), as its IPPO baseline makes it.
    Its info carries each cook's ``shaped_reward`` (for ``env.shaping``)."""
    import jaxmarl
    from jaxmarl.environments.overcooked import overcooked_layouts
    if layout not in overcooked_layouts:
        from ..core.config import ConfigError
        raise ConfigError(f"env.layout: got {layout!r}; expected one of {', '.join(sorted(overcooked_layouts))}")
    import warnings
    with warnings.catch_warnings():      # JaxMARL suggests OvercookedV2; its baselines' numbers are on this one
        warnings.simplefilter("ignore", DeprecationWarning)
        return jaxmarl.make("overcooked", layout=overcooked_layouts[layout], max_steps=max_steps)
