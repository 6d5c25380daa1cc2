"""Run JaxMARL's own feed-forward IPPO baseline (``baselines/IPPO/ippo_ff_mpe.py`` or ``ippo_ff_overcooked.py``
from a checkout of https://github.com/FLAIROx/JaxMARL) on this machine, to set beside ``medoe bench parity``.

    python benchmarks/jaxmarl_peer.py --repo PATH/TO/JaxMARL --task overcooked --steps 1000000 --seeds 3

Nothing of JaxMARL's is copied here: its script is imported from the checkout and its ``make_train`` runs
unchanged, at its published config (``baselines/IPPO/config/*.yaml``; Overcooked on cramped_room, as issue 27
measured). Three of the script's imports are supplied only when they cannot be imported:

* ``wandb``, ``hydra`` and ``omegaconf`` (logging, the command line and its config; the script's training code
  does not use them), and ``jax.debug.callback``, through which the script logs each update to W&B, a no-op;
* ``distrax``, whose ``Categorical`` the network returns: the PyPI build of distrax needs a
  tensorflow-probability that does not import on JAX 0.10. The stand-in samples with
  ``jax.random.categorical`` and gives ``log_prob`` and ``entropy`` from ``log_softmax``: the same
  distribution, other random numbers.

Printed: the time to compile, the env-steps/s of the whole population (``NUM_SEEDS`` runs ``vmap``-ped, as
the script does), and our evaluator on the final policies: the team return (sum over agents) of 32 episodes
per seed, sampling from the policy, mean ± sd over seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import types
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import yaml


def _stand_ins() -> None:
    for name in ("wandb", "hydra"):
        try:
            if name == "wandb":              # always the stand-in: the script logs to W&B from its callbacks,
                raise ImportError(name)      # and a real wandb refuses a log before an init (main() does that)
            __import__(name)
        except Exception:                                   # noqa: BLE001 - any import failure: stand in
            module = types.ModuleType(name)
            module.init = module.log = module.finish = lambda *a, **k: None
            module.main = lambda *a, **k: (lambda fn: fn)
            sys.modules[name] = module
    try:
        import omegaconf  # noqa: F401
    except Exception:                                       # noqa: BLE001 - used only by the script's main()
        module = types.ModuleType("omegaconf")
        module.OmegaConf = type("OmegaConf", (), {"to_container": staticmethod(lambda config, **_: config)})
        sys.modules["omegaconf"] = module
    try:
        import distrax  # noqa: F401
    except Exception:                                       # noqa: BLE001
        module = types.ModuleType("distrax")

        class Categorical:
            def __init__(self, logits):
                self.logits = logits

            def sample(self, seed):
                return jax.random.categorical(seed, self.logits)

            def log_prob(self, value):
                log_p = jax.nn.log_softmax(self.logits)
                return jnp.take_along_axis(log_p, value[..., None].astype(jnp.int32), axis=-1)[..., 0]

            def entropy(self):
                log_p = jax.nn.log_softmax(self.logits)
                return -jnp.sum(jnp.exp(log_p) * log_p, axis=-1)

        module.Categorical = Categorical
        sys.modules["distrax"] = module


def load(repo: Path, task: str, steps: int, seeds: int, seed: int):
    _stand_ins()
    # the script hands every update's metrics to W&B through jax.debug.callback (a stand-in here): a host
    # callback under vmap over seeds deadlocks on a CPU split into devices, and it times nothing of the
    # training; it is made a no-op for the script's make_train
    jax.debug.callback = lambda *args, **kwargs: None
    sys.path.insert(0, str(repo / "baselines" / "IPPO"))
    script = "ippo_ff_mpe" if task == "mpe" else "ippo_ff_overcooked"
    peer = __import__(script)
    config = yaml.safe_load((repo / "baselines" / "IPPO" / "config" / f"{script}.yaml").read_text())
    for k, v in config.items():          # 2.5e6 and 5e6 are strings to YAML 1.1, floats to OmegaConf (hydra)
        if isinstance(v, str):
            try:
                config[k] = float(v)
            except ValueError:
                pass
    config.update({"TOTAL_TIMESTEPS": float(steps), "NUM_SEEDS": seeds, "SEED": seed, "WANDB_MODE": "disabled"})
    if task == "overcooked":
        from jaxmarl.environments.overcooked import overcooked_layouts
        config["ENV_KWARGS"] = {"layout": overcooked_layouts["cramped_room"]}
    return peer, config


def evaluate(peer, config, params, episodes: int, key) -> float:
    """Team return (sum over agents) of ``episodes`` episodes of one seed's final policy, sampled."""
    import jaxmarl
    env = jaxmarl.make(config["ENV_NAME"], **config["ENV_KWARGS"])
    net = peer.ActorCritic(env.action_space(env.agents[0]).n, activation=config["ACTIVATION"])

    def episode(k):
        k_reset, k_run = jax.random.split(k)
        obs, state = env.reset(k_reset)

        def step(carry, k_step):
            obs, state, alive, total = carry
            k_act, k_env = jax.random.split(k_step)
            keys = jax.random.split(k_act, len(env.agents))
            actions = {a: net.apply(params, obs[a].ravel())[0].sample(seed=keys[i]) for i, a in enumerate(env.agents)}
            obs, state, reward, done, _ = env.step(k_env, state, actions)
            total = total + alive * sum(reward[a] for a in env.agents)
            return (obs, state, alive * (1.0 - done["__all__"]), total), None

        length = int(getattr(env, "max_steps", 400)) + 1
        (_, _, _, total), _ = jax.lax.scan(step, (obs, state, 1.0, 0.0), jax.random.split(k_run, length))
        return total
    return float(jnp.mean(jax.jit(jax.vmap(episode))(jax.random.split(key, episodes))))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repo", required=True, type=Path, help="a checkout of FLAIROx/JaxMARL")
    parser.add_argument("--task", choices=["mpe", "overcooked"], required=True)
    parser.add_argument("--steps", type=int, required=True, help="TOTAL_TIMESTEPS (the learning rate anneals over it)")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = parser.parse_args(argv)
    peer, config = load(args.repo, args.task, args.steps, args.seeds, args.seed)
    rngs = jax.random.split(jax.random.PRNGKey(args.seed), args.seeds)
    t0 = time.perf_counter()
    train = jax.jit(jax.vmap(peer.make_train(config))).lower(rngs).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    out = jax.block_until_ready(train(rngs))
    train_s = time.perf_counter() - t0
    updates = int(config["TOTAL_TIMESTEPS"] // config["NUM_STEPS"] // config["NUM_ENVS"])
    env_steps = updates * config["NUM_STEPS"] * config["NUM_ENVS"] * args.seeds
    params = out["runner_state"][0].params
    team = [evaluate(peer, config, jax.tree_util.tree_map(lambda x: x[i], params), args.episodes,
                     jax.random.PRNGKey(1000 + i)) for i in range(args.seeds)]
    row = {"task": args.task, "steps": args.steps, "seeds": args.seeds, "compile_s": compile_s, "train_s": train_s,
           "env_steps_per_s": env_steps / train_s, "team_return": team, "team_mean": float(np.mean(team)),
           "team_sd": float(np.std(team, ddof=1)) if len(team) > 1 else 0.0}
    print(f"JaxMARL IPPO {args.task}, {args.steps:,} steps x {args.seeds} seeds: compile {compile_s:.1f}s, "
          f"{row['env_steps_per_s']:,.0f} env-steps/s; team return {row['team_mean']:.1f} ± {row['team_sd']:.1f} "
          f"(per seed {', '.join(f'{t:.1f}' for t in team)})")
    if args.json:
        args.json.write_text(json.dumps(row, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
