"""``report.md``: the page that assembles the provenance, ledger, figures, tables and episodes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from ...core.io import atomic_write, write_text
from ...core.records import read_curriculum
from ...core.style import ABLATION_LEGEND, ARM_NAMES, arm_label
from ...core.paper import claims as paper_claims, paper_data
from ..tables import Fit, fit_markdown, table_fit
from .aggregate import TABLE1_ROWS_NOTE, analyse_once, arm_summary_lines, aggregate_iqm, table1
from .episodes import episode_gifs
from .figures import BAND_RULE, figure3, figure4, figure5, figure_tables
from ..records import ArmSummary, LedgerEntry
from .ledger import LEDGER_NOTE, PerTable, ledger, ledger_markdown, per_table, per_table_markdown
from .provenance import provenance, provenance_of_rows
from .rows import forgetting_curves, shipped_csv, summarise, tidy_rows, unfinished_exploration, write_csv


@dataclasses.dataclass
class Report:
    """What ``medoe report`` found (``report.json`` is its ``to_json()``)."""
    rows: int                                      # evaluations read (results.csv's rows)
    summary: dict[tuple[str, str], ArmSummary]
    ledger: list[LedgerEntry]
    iqm: dict | str
    figures: dict[str, list[str]]                  # env -> the arms Figure 3 draws
    per_table: PerTable | None
    table_fit: Fit | None

    def to_json(self) -> dict:
        return {"rows": self.rows, "summary": {f"{e}/{a}": s.to_json() for (e, a), s in self.summary.items()},
                "ledger": [dataclasses.asdict(e) for e in self.ledger], "iqm": self.iqm, "figures": self.figures,
                "per_table": ({str(ts): {k: e.verdict for k, e in v.items()} for ts, v in self.per_table.verdicts.items()}
                              if self.per_table else None),
                "table_fit": self.table_fit.to_json() if self.table_fit else None}

    def claims_line(self, results: str | Path) -> str:
        """What ``medoe report`` ends with: the page, the evaluations read and the claims per verdict."""
        counts = {}
        for e in self.ledger:
            counts[e.verdict] = counts.get(e.verdict, 0) + 1
        return (f"{Path(results) / 'report.md'}: {self.rows:,} evaluations; claims: "
                + ", ".join(f"{n} {v}" for v, n in counts.items()))


def study_name(results: Path, records) -> str:
    """What a report's title calls its study: the curricula it read, by name (and budget), else the results
    folder's own name; never a path of the machine that wrote it."""
    names = sorted({r.name + (f" (budget {r.budget})" if r.budget else "") for _, r in records})
    return ", ".join(names) if names else Path(results).resolve().name


def report(results: str | Path, render_episodes: bool = True) -> Report:
    """Everything ``medoe report`` writes under ``results``; ``render_episodes`` False skips the episode GIFs
    (``--no-render``)."""
    results = Path(results)
    rows, walls = tidy_rows(results)
    records = [(p, read_curriculum(p)) for p in sorted(results.rglob("curriculum.json"))]
    shipped = None if records else shipped_csv(results)      # shipped without its run folders: the table alone
    if shipped is None:
        write_csv(rows, results / "results.csv")
    render_episodes = render_episodes and shipped is None
    data = paper_data()
    summary = summarise(rows, walls, data["levels"])
    every_claim = paper_claims(data)
    ran = {env for env, _ in summary}
    claims = [c for c in every_claim if c.env in ran]         # a study's report lists the claims of its envs
    left_out = sorted({c.env for c in every_claim} - ran)
    for key, why in unfinished_exploration(records).items():
        if key in summary:
            summary[key].unfinished = why
    forgetting = forgetting_curves(results)
    drawn = figure3(rows, results / "figure3.png", data["levels"])
    ablations = {env: figure5(rows, env, results / f"figure5-{env}.png") for env in drawn}
    has_fig4 = figure4(forgetting, results / "figure4.png")
    entries = ledger(summary, claims, forgetting)
    iqm = aggregate_iqm(summary)
    analyse = analyse_once()       # Table 1 and the table fit read the same populations: each analysed once
    t1 = table1(results, results / "figure-policy.png", analyse) if "chainball" in drawn and not shipped else None
    tables = per_table(rows, data["levels"], claims)
    fit = table_fit(results, analyse=analyse) if tables and not shipped else None
    best = fit.best_fitting if fit else []
    has_tables_fig = (figure_tables(tables, results / "figure-tables.png", best)
                      if tables else False)

    lines = [*_head_lines(results, records, rows, shipped, summary),
             *_ledger_lines(claims, entries, tables, left_out, every_claim),
             *_tables_lines(tables, best, has_tables_fig, fit),
             *_figure_lines(summary, drawn, ablations, data["levels"], t1, has_fig4),
             *_episode_lines(results, records, shipped, render_episodes),
             *_aggregate_lines(iqm)]
    text = "\n".join(lines) + "\n"
    write_text(results / "report.md", text)
    out = Report(len(rows), summary, entries, iqm, drawn, tables, fit)
    atomic_write(results / "report.json", (json.dumps(out.to_json(), indent=1, default=str) + "\n").encode())
    return out


def _head_lines(results: Path, records, rows, shipped, summary) -> list[str]:
    """The title, the provenance, what the numbers are and the arms' names."""
    return [f"# Reproduction report: {study_name(results, records)}", "",
            *(provenance(results, records, rows) if shipped is None else provenance_of_rows(shipped, rows)),
            f"From {len(rows):,} evaluations of {sum(s.runs for s in summary.values())} runs "
            f"(`results.csv`). Final = a run's last evaluation; AUC = the mean of its evaluations; 95% CIs "
            f"over runs (Student t); steps to the level: the first N_tot at which the arm's mean curve reaches "
            f"it (curriculum arms include their sub-task steps). Figures: one colour per arm throughout; "
            f"{BAND_RULE}.", "", f"Names: {', '.join(f'{k} = {v}' for k, v in ARM_NAMES.items())}. "
            f"{ABLATION_LEGEND}", "", "## Claims ledger", ""]


def _ledger_lines(claims, entries, tables, left_out, every_claim) -> list[str]:
    """The claims ledger of the environments these results hold (or why there is none)."""
    if not claims:
        return [f"The paper's claims concern {', '.join(sorted({c.env for c in every_claim}))}; none of "
                f"them is in these results, so there is no ledger."]
    lines = []
    if tables:
        lines += [f"Pooled over every run of the {len(tables.seeds)} Chainball tables (each table is its own "
                  f"task: see *Chainball over many tables* for the claims table by table).", ""]
    lines += [*ledger_markdown(entries), "", LEDGER_NOTE]
    if left_out:
        lines += ["", f"The claims of the environments these results do not hold ({', '.join(left_out)}) "
                      f"are left out: each study's report lists those of the environments it ran."]
    return lines


def _tables_lines(tables, best, has_tables_fig: bool, fit) -> list[str]:
    """Chainball over many tables: the claims table by table, their figure, and which tables fit the paper."""
    if not tables:
        return []
    lines = ["", "## Chainball over many tables", "", *per_table_markdown(tables, best), ""]
    if has_tables_fig:
        lines += ["![per table](figure-tables.png)", ""]
    if fit:
        lines += ["### Which tables fit the published numbers", "", *fit_markdown(fit), ""]
    return lines


def _figure_lines(summary, drawn, ablations, levels, t1, has_fig4: bool) -> list[str]:
    """Figure 3 with each environment's arm summary (and its Figure 5), Table 1, Figure 4."""
    lines = ["", "## Figure 3: learning curves", "", "![figure 3](figure3.png)", ""]
    for env in sorted(drawn):
        lines += arm_summary_lines(summary, env, levels)
        if ablations.get(env):
            lines += ["", f"Figure 5 ({env}): ![ablation](figure5-{env}.png)"]
        lines.append("")
    if t1:
        lines += ["## Table 1: equilibrium analysis (Chainball), ours beside the paper's", "", *TABLE1_ROWS_NOTE,
                  "", "The paper's rows are its Naive STC (48 runs).", "", t1, "",
                  "At a glance, per arm and state, the share of runs whose most likely joint action is optimal "
                  "(100 − the sub-optimal row):", "", "![policy picture](figure-policy.png)", ""]
    if has_fig4:
        lines += ["## Figure 4: forgetting", "", "![figure 4](figure4.png)", ""]
    return lines


def _episode_lines(results: Path, records, shipped, render_episodes: bool) -> list[str]:
    """The episode GIFs: those a shipped report came with, or (``render_episodes``) one MEDoE and one Naive STC
    episode of the same target team, rendered now."""
    lines = []
    if shipped is not None and sorted(results.glob("episode-*.gif")):
        lines += ["## Episodes", "", "As the report that came with the results rendered them (a report rebuilt from "
                  "`results.csv` renders none: the teams are not here):", "",
                  *[f"![{p.stem}]({p.name})" for p in sorted(results.glob("episode-*.gif"))], ""]
    if render_episodes:
        gifs, seconds = episode_gifs(records, results)
        if gifs:
            lines += ["## Episodes", "", "One evaluation episode (seed 0) of a final MEDoE team and of the same "
                      f"target team under Naive STC, as `medoe render` draws them ({seconds:.1f} s to render; "
                      "`medoe report --no-render` skips this):", "", *gifs, ""]
    return lines


def _aggregate_lines(iqm) -> list[str]:
    """The interquartile mean over environments per arm (or why there is none)."""
    lines = ["## Aggregate over environments", ""]
    if isinstance(iqm, str):
        return lines + [iqm + "."]
    lines += ["Interquartile mean of the final normalised return, stratified bootstrap 95% CI (rliable), "
              f"over {', '.join(next(iter(iqm.values()))['envs'])}:", "", "| arm | runs per env | IQM | 95% CI |",
              "|---|---:|---:|---:|"]
    for arm, v in iqm.items():
        lines.append(f"| {arm_label(arm)} | {v['runs']} | {v['iqm']:.3f} | [{v['lo']:.3f}, {v['hi']:.3f}] |")
    return lines
