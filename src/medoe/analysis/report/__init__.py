"""``medoe report DIR``: the paper's figures, tables and claims from the results on disk, ours beside the paper's.

Everything comes from files: every ``curriculum.json`` under DIR (a curriculum's record: its fine-tuning
population with each run's arm and team, its from-scratch baselines, the sub-task steps, the budget and the
code that wrote it), each run's ``metrics.jsonl`` and, where present, ``forgetting.json`` (``medoe
forgetting``). Written beside them:

* ``results.csv``: the tidy table, one row per run x evaluation (study, env, arm, kind, team, seed, sub-task
  steps, steps, N_tot = sub-task + own steps, team return, normalised return, Chainball table seed);
* ``report.md``: first the provenance (medoe version and commit of the report and of the results, date,
  budget, machine, wall time, Chainball table seeds, and per stage our steps and runs beside the paper's);
  the claims ledger (each claim of ``medoe/data/paper.yaml`` with the paper's value or "direction only", our
  numbers and effect, and a verdict: ``verdicts``); with several Chainball tables, the claims table by table
  and which tables fit the published numbers (``tables``); ``figure3.png`` (per environment every arm's mean
  and band over runs, curriculum arms shifted right by their sub-task steps), ``figure5-ENV.png`` (the
  ablation cells ``medoe-XYZ``), ``figure4.png`` (forgetting), ``figure-tables.png`` (per table, sorted), a
  summary table per environment and arm (final return mean ± 95% CI, steps to the level, area under the
  curve, wall time), Table 1 (Chainball, ours beside the paper's, its rows explained), and the interquartile
  mean with stratified-bootstrap CIs over environments (``rliable``, the optional ``report`` extra).

Definitions. A run's *final* return is its last evaluation; its *AUC* is the mean of its evaluations (the area
under its curve divided by the span, evaluations being evenly spaced); *steps to level* is the first N_tot at
which the arm's mean curve reaches the environment's level (``paper.yaml``'s ``levels``: 0.9; 0.75 on
football; none for an environment without return bounds or a level); 95% CIs are Student-t intervals over
runs (``stats.mean_ci95``). Names, arm order, colours and bands follow ``core.style`` everywhere.
"""

from .aggregate import aggregate_iqm, analyse_once, arm_summary_lines, policy_picture, summary_is_raw, table1
from .episodes import episode_gifs
from .figures import BAND_RULE, figure3, figure4, figure5, figure_tables
from .ledger import LEDGER_NOTE, ledger, ledger_markdown, per_table, per_table_markdown
from .page import report
from .provenance import provenance, ranges
from .rows import (COLUMNS, arm_runs, env_metrics, forgetting_curves, mean_curve, summarise, tidy_rows,
                   unfinished_exploration, write_csv)

__all__ = ["BAND_RULE", "COLUMNS", "LEDGER_NOTE", "aggregate_iqm", "analyse_once", "arm_summary_lines", "arm_runs", "env_metrics", "episode_gifs",
           "figure3", "figure4", "figure5", "figure_tables", "forgetting_curves", "ledger", "ledger_markdown",
           "mean_curve", "per_table", "per_table_markdown", "policy_picture", "provenance", "ranges", "report", "summarise",
           "summary_is_raw", "table1", "tidy_rows", "unfinished_exploration", "write_csv"]
