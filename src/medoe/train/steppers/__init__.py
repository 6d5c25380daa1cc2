"""How a population's updates and evaluations are computed: the ``Stepper`` protocol, and its two forms.

* ``compiled.CompiledStepper`` -- JAX environments (Chainball, Overcooked, VMAS football, the matrix game, a user's
  JAX env): the rollout compiled into the update, chunks of updates in one compiled call, the population mapped over
  the runs and split over the devices;
* ``host.HostStepper`` -- environments stepped from Python (VMAS football's vmas backend, a PettingZoo
  ParallelEnv), for every algorithm: the algorithm's acting, collecting, evaluation and update functions compiled
  (its ``HostCollector``: ``algos.host``), the environments stepped between them.

Both call the same functions of the algorithm (``PPO.act``, ``PPO.learn`` / ``train_step``, ``evaluate``;
QMIX's twins), through the ``algos.protocol.Algorithm`` contract alone, and ``loop.PopulationTrainer`` drives
either.
"""

from __future__ import annotations

from typing import Any, Iterator, NamedTuple, Protocol


class Advance(NamedTuple):
    """One piece of a chunk of updates, as ``Stepper.advance`` yields it."""
    states: Any              # the population's state after the piece
    updates: int             # updates the piece did
    sums: dict | None        # the chunk's summed statistics [slots] (numpy): its last piece only, else None
    episodes: Any            # the chunk's finished episodes (``rollout.EpisodeStats``, numpy): its last piece only
    chunk_sums: Any = None   # before the chunk's last piece: what its pieces have summed so far (what a stop
                             # there checkpoints, and ``advance`` continues from); None after the last

    @property
    def last(self) -> bool:
        return self.sums is not None


class Stepper(Protocol):
    """What ``loop.PopulationTrainer`` needs of a stepper. It is constructed as
    ``Stepper(cfg, runs, start, algo_cfg, env, algo=None)`` (the config, the population's ``RunSpec`` list, the
    fine-tuning start (``FineTuneStart``) or None, the algorithm's config with or without its experience buffer,
    the environment ``envs.build.build_env(cfg)`` if the caller has it already, else None, and the algorithm
    ``algos.make_algo`` built of them if the caller has it already, else None) and then sets:"""

    env: Any                 # the environment or host task: agents, n_agents, return_bounds()
    algo: Any                # the algorithm (``algos.Algorithm``: PPO, QMIX)
    padded: int              # run slots: the runs, then padding copies of the last one
    devices: list            # the JAX devices the population lives on
    compile_time: float      # seconds spent compiling (set by ``build``)
    checkpoint_meta: dict    # extra fields of every checkpoint's metadata
    resume_note: str         # said after "resuming from update N" (what a resume does not restore)
    population_fields: dict  # extra fields of ``population.json``
    memory_guarded: bool     # the trainer estimates the population's memory before building it (train.memory)

    def build(self, tables) -> tuple[Any, list[str]]:
        """Compile, and return (the population's fresh state, the names of an update's statistics), from
        ``build.PopulationTables`` (hyperparameters, start trees, init keys, evaluation roots)."""

    def place(self, tree) -> Any:
        """Host (numpy) arrays with a leading run axis, put where the population lives."""

    def restore(self, state) -> Any:
        """A checkpoint's population state (numpy), placed for training."""

    def advance(self, states, hp, update: int, n_updates: int, seconds: float | None = None,
                chunk_sums=None) -> Iterator[Advance]:
        """Run updates ``update`` .. ``update + n_updates`` in pieces of about ``seconds`` at most (where it
        can), continuing a chunk whose earlier pieces summed ``chunk_sums`` (a checkpoint's, numpy) where given;
        yields an ``Advance`` per piece."""

    def evaluate(self, states, hp, eval_roots, update: int):
        """``[runs, eval.episodes, n_agents]`` returns of the population's evaluation at ``update`` (numpy)."""

    def describe(self) -> str:
        """One line: where and how the population runs."""

    def records(self, steps_done: int) -> tuple[dict, dict]:
        """Extra fields of ``summary.json``'s timing, and of its machine (backend, device kind, batching)."""


__all__ = ["Advance", "Stepper"]
