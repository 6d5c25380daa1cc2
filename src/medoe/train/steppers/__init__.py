"""How a population's updates and evaluations are computed: the ``Stepper`` protocol, and its two forms.

* ``compiled.CompiledStepper`` -- JAX environments (Chainball, Overcooked, the matrix game, a user's JAX env):
  the rollout compiled into the update, chunks of updates in one compiled call, the population mapped over
  the runs and split over the devices;
* ``host.HostStepper`` / ``host.HostQMIXStepper`` -- environments stepped from Python (VMAS football, a
  PettingZoo ParallelEnv): the algorithm's acting, evaluation and update functions compiled, the
  environments stepped between them.

Both call the same functions of the algorithm (``PPO.act``, ``PPO.learn`` / ``train_step``, ``evaluate``;
QMIX's twins), and ``loop.PopulationTrainer`` drives either.
"""

from __future__ import annotations

from typing import Any, Iterator, Protocol


class Stepper(Protocol):
    """What ``loop.PopulationTrainer`` needs of a stepper. It is constructed as
    ``Stepper(cfg, runs, start, algo_cfg, env)`` (the config, the population's ``RunSpec`` list, the fine-tuning
    start or None, the algorithm's config with or without its experience buffer, and the environment
    ``envs.build.build_env(cfg)`` if the caller has it already, else None) and then sets:"""

    env: Any                 # the environment or host task: agents, n_agents, return_bounds()
    algo: Any                # the algorithm object (PPO, QMIX)
    padded: int              # run slots: the runs, then padding copies of the last one
    devices: list            # the JAX devices the population lives on
    compile_time: float      # seconds spent compiling (set by ``build``)
    checkpoint_meta: dict    # extra fields of every checkpoint's metadata
    resume_note: str         # said after "resuming from update N" (what a resume does not restore)

    def build(self, tables) -> tuple[Any, list[str]]:
        """Compile, and return (the population's fresh state, the names of an update's statistics), from
        ``loop.PopulationTables`` (hyperparameters, start trees, init keys, evaluation roots)."""

    def place(self, tree) -> Any:
        """Host (numpy) arrays with a leading run axis, put where the population lives."""

    def restore(self, state) -> Any:
        """A checkpoint's population state (numpy), placed for training."""

    def advance(self, states, hp, update: int, n_updates: int, seconds: float | None = None) -> Iterator[tuple]:
        """Run updates ``update`` .. ``update + n_updates`` in pieces of about ``seconds`` at most (where it
        can); yields ``(states, updates done, summed statistics [slots], episodes)`` per piece, ``episodes``
        (``rollout.EpisodeStats``) having the summed returns, lengths and count of the episodes the piece
        finished; a piece whose statistics are carried into the next yields None for both."""

    def carry(self) -> Any:
        """What an unfinished chunk has carried so far (numpy), for a checkpoint; None between chunks."""

    def resume_carry(self, sums) -> None:
        """Continue the unfinished chunk a checkpoint's ``carry`` came from."""

    def evaluate(self, states, hp, eval_roots, update: int):
        """``[runs, eval.episodes, n_agents]`` returns of the population's evaluation at ``update`` (numpy)."""

    def describe(self) -> str:
        """One line: where and how the population runs."""

    def population_info(self) -> dict:
        """Extra fields of ``population.json``."""

    def timing(self, steps_done: int) -> dict:
        """Extra fields of ``summary.json``'s timing."""

    def computation(self) -> dict:
        """How the runs were computed (``summary.json``'s machine): backend, device kind, batching."""


__all__ = ["Stepper"]
