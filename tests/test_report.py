"""``medoe report``: the tidy table, the statistics against scipy, the figures and the claims ledger's verdicts."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from medoe.cli import main
from medoe.core.config import ConfigError
from medoe.analysis.report import figure3, report, summarise, tidy_rows
from medoe.analysis.verdicts import welch
from medoe.core.stats import mean_ci95, t_quantile_975


def test_confidence_intervals_match_scipy():
    rng = np.random.default_rng(0)
    x = rng.normal(0.6, 0.1, 17)
    m, h = mean_ci95(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert np.isclose(m - h, lo) and np.isclose(m + h, hi)
    y = rng.normal(0.5, 0.3, 9)
    d, h, _ = welch(x, y)
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(0.95)
    assert np.isclose(d - h, ci.low) and np.isclose(d + h, ci.high)
    # one Student t for both (scipy's), exact at few runs, where a rounded table was off in the 4th digit
    assert t_quantile_975(1) == stats.t.ppf(0.975, 1) and t_quantile_975(2.5) == stats.t.ppf(0.975, 2.5)
    assert np.isnan(t_quantile_975(0)) and t_quantile_975(float("inf")) == 1.959964


def test_the_report_names_every_arm_one_way():
    from medoe.core.style import arm_colour, arm_label
    assert arm_label("medoe-Tak") == "medoe-Tak" and arm_label("naive") == "Naive STC"
    assert arm_colour("medoe-Tak") == arm_colour("medoe") and arm_colour("medoe----") == arm_colour("bp")
    # the main arms: their fixed palette colours (MEDoE's green, as medoe-Tak's; STC + BP's orange)
    assert arm_colour("naive") == "#1f77b4" and arm_colour("medoe") == "#2ca02c" and arm_colour("bp") == "#ff7f0e"
    # a user's arm: none of the main arms' colours, and the same in every process (whatever Python's hash
    # seed), so every figure of every report draws it alike; different arms spread over the spare colours
    import os
    import subprocess
    import sys
    from medoe.core.style import ARM_NAMES
    mine = [f"my-arm-{i}" for i in range(24)]
    known = {arm_colour(a) for a in ARM_NAMES}
    here = [arm_colour(a) for a in mine]
    assert not known & set(here) and len(set(here)) >= 6, here
    show = f"from medoe.core.style import arm_colour; print(*(arm_colour(a) for a in {mine!r}))"
    for seed in ("1", "2"):
        done = subprocess.run([sys.executable, "-c", show], capture_output=True, text=True, timeout=120,
                              env={**os.environ, "PYTHONHASHSEED": seed})
        assert done.returncode == 0 and done.stdout.split() == here, (seed, done)


def read_csv(path: Path) -> list[dict]:
    """results.csv as typed rows (the report writes it; nothing of medoe reads it back)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k in ("subtask_steps", "step", "n_tot"):
            r[k] = int(r[k])
        for k in ("team_return", "normalised_return"):
            r[k] = float(r[k])
    return rows


def _row(**fields):
    """An evaluation row (the analysis's ``EvalRow``) with these fields, the rest neutral."""
    from medoe.analysis.records import EvalRow
    base = dict(study="toy", env="chainball", arm="naive", kind="curriculum", team="", seed=0, run="r",
                subtask_steps=0, step=0, n_tot=0, team_return=0.0, normalised_return=0.0, table_seed="")
    return EvalRow(**{**base, **fields})


def _fake_results(root: Path) -> Path:
    """A curriculum record with 3 arms x 2 runs and one baseline x 3 runs, evaluations every 100 steps."""
    rng = np.random.default_rng(1)
    ft_dir, b_dir = root / "runs" / "toy" / "toy-finetune", root / "runs" / "toy" / "baseline-ippo"
    per_run, k = [], 0
    for arm, level in (("naive", 0.5), ("medoe", 0.95), ("medoe-T--", 0.7)):
        for s in range(2):
            name = f"run-{k:03d}"
            (ft_dir / name).mkdir(parents=True)
            (ft_dir / name / "metrics.jsonl").write_text("".join(
                json.dumps({"step": t * 100, "eval/team_return": level * t / 4, "eval/normalised_return":
                            level * t / 4 + rng.normal(0, 0.01)}) + "\n" for t in range(5)))
            per_run.append({"name": name, "arm": arm, "team": f"team-{s}", "seed": s})
            k += 1
    (ft_dir / "config.yaml").write_text("algo: {name: ippo, actor: {kind: mlp, hidden: [64, 64]}, critic: {kind: mlp, "
                                        "hidden: [64, 64]}, n_epochs: 16}\neval: {episodes: 50}\n")
    b_runs = []
    for s in range(3):
        (b_dir / f"run-{s:03d}").mkdir(parents=True)
        (b_dir / f"run-{s:03d}" / "metrics.jsonl").write_text("".join(
            json.dumps({"step": t * 200, "eval/team_return": 0.0, "eval/normalised_return": 0.0}) + "\n"
            for t in range(5)))
        b_runs.append({"name": f"run-{s:03d}", "seed": s})
    summary = lambda runs: {"name": "toy", "env": "overcooked", "algo": "ippo", "steps_per_run": 800,  # noqa: E731
                            "runs": len(runs), "final": {"metric": "eval/normalised_return", "mean": 0.0, "ci95": 0.0},
                            "per_run": runs, "timing": {"train_s": 12.0}}
    record = {"name": "toy", "finetune": {"dir": str(ft_dir), "arms": ["naive", "medoe", "medoe-T--"],
                                          "summary": summary(per_run), "offset_steps": 400},
              "baselines": [{"label": "ippo", "dir": str(b_dir), "summary": summary(b_runs)}], "source_steps": 400}
    (root / "runs" / "toy" / "curriculum.json").write_text(json.dumps(record))
    return root / "runs"


def test_report_from_results_on_disk(tmp_path, capsys):
    results = _fake_results(tmp_path)
    assert main(["report", str(results)]) == 0
    assert "report.md" in capsys.readouterr().out
    rows = read_csv(results / "results.csv")
    assert len(rows) == 6 * 5 + 3 * 5
    assert {r["arm"] for r in rows} == {"naive", "medoe", "medoe-T--", "ippo"}
    medoe = [r for r in rows if r["arm"] == "medoe"]
    assert all(r["n_tot"] == r["step"] + 400 for r in medoe)          # N_tot includes the sub-task steps
    with open(results / "results.csv") as f:
        assert next(csv.reader(f))[:4] == ["study", "env", "arm", "kind"]
    tidy, walls = tidy_rows(results)
    summary = summarise(tidy, walls)
    assert summary[("overcooked", "medoe")].runs == 2 and summary[("overcooked", "ippo")].final == 0.0
    assert summary[("overcooked", "medoe")].steps_to_level == 800          # 0.9 first reached at step 400
    # one line per main arm in Figure 3, the ablation cell in Figure 5
    assert figure3(tidy, tmp_path / "f3.png", {"overcooked": 0.9}) == {"overcooked": ["ippo", "medoe", "naive"]}
    assert (results / "figure3.png").stat().st_size > 0 and (results / "figure5-overcooked.png").exists()
    text = (results / "report.md").read_text()
    assert "## Claims ledger" in text and "Overcooked: IPPO and MAPPO from scratch" in text
    assert "| MEDoE | curriculum | 2 |" in text and "| medoe-T-- | curriculum | 2 |" in text
    assert "## Provenance" in text and "Budget: not recorded" in text and "medoe-XYZ" in text
    # the learner beside the paper's: a departure in bold, an agreement plain, an unknown config "?"
    assert "| **[64, 64]** | [256, 128] | 16 | 16 | **50** | 100 |" in text
    assert "| – | [256, 128] | – | 16 | – | 100 |" in text          # the baseline's folder has no config.yaml
    out = report(results)
    verdicts = {e.id: e.verdict for e in out.ledger}
    assert verdicts["oc-medoe-beats-bp"] == "not run"
    assert verdicts["oc-naive-above-ppo"] == "reproduced"


def test_report_refuses_a_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no curriculum.json under it, and no results.csv" in capsys.readouterr().err


def test_a_shipped_results_csv_alone_rebuilds_the_ledger_and_keeps_the_table(tmp_path):
    import lzma
    import shutil
    results = _fake_results(tmp_path)
    first = report(results, render_episodes=False)
    for packed in (False, True):                       # results.csv, and results.csv.xz
        shipped = tmp_path / f"shipped-{packed}"
        shipped.mkdir()
        table = (results / "results.csv").read_bytes()
        if packed:
            (shipped / "results.csv.xz").write_bytes(lzma.compress(table))
        else:
            (shipped / "results.csv").write_bytes(table)
        shutil.copy(results / "figure3.png", shipped / "episode-toy-medoe.gif")   # a GIF the original report had
        again = report(shipped)
        assert [(e.id, e.verdict, e.ours) for e in again.ledger] == [(e.id, e.verdict, e.ours) for e in first.ledger]
        text = (shipped / "report.md").read_text()
        assert text.startswith(f"# Reproduction report: {shipped.name}\n")
        assert "rebuilt from `results.csv" in text and "| toy | MEDoE | 400 | 10,000,000 | 2 | 16 |" in text
        assert "![episode-toy-medoe](episode-toy-medoe.gif)" in text
        if not packed:
            assert (shipped / "results.csv").read_bytes() == table           # read, never rewritten


def test_reproduce_plans_the_curriculum_and_its_ablation():
    from medoe.studies.bench import _config_path
    from medoe.curriculum import load_curriculum
    from medoe.studies.reproduce import describe, plan
    steps = plan("chainball", "quick")
    assert [name for name, _ in steps] == ["chainball", "chainball-ablation"]
    cfg, base = load_curriculum(_config_path("chainball/curriculum.yaml"), steps[1][1])
    text, runs, env_steps = describe(cfg, base)
    assert "fine-tuning: 4 target teams x 8 arms x 1 seed(s) = 32 runs x 200,000 steps" in text
    assert runs == 2 + 2 + 32 and env_steps == 4 * 100_000 + 32 * 200_000
    text, runs, env_steps = describe(cfg, base, sources_reused=True)      # the ablation reuses the zoo teams
    assert "reused" in text and runs == 32 and env_steps == 32 * 200_000


def test_an_environment_without_return_bounds_is_summarised_by_its_team_return():
    from medoe.analysis.report import aggregate_iqm, summarise
    rows = [_row(env="mypkg:make", arm=arm, run=f"{arm}{k}", n_tot=step, team_return=-10.0 + k + step / 1000,
                 normalised_return=float("nan"))
            for arm in ("naive", "medoe") for k in range(3) for step in (0, 1000)]
    summary = summarise(rows, levels={})
    assert summary[("mypkg:make", "naive")].metric == "team_return"
    assert summary[("mypkg:make", "naive")].final == -8.0           # mean of -9, -8, -7
    assert "no environment here has a normalised return" in aggregate_iqm(summary)


def test_the_aggregates_iqm_is_rliables_bit_for_bit():
    metrics = pytest.importorskip("rliable.metrics")
    from medoe.analysis.report.aggregate import iqm
    rng = np.random.default_rng(0)
    for i in range(300):                 # runs x tasks, with ties (scores on a grid) and without
        shape = (int(rng.integers(1, 30)), int(rng.integers(1, 5)))
        x = rng.normal(size=shape) if i % 2 else rng.integers(0, 5, size=shape) / 4
        assert iqm(x) == metrics.aggregate_iqm(x)
    assert iqm(np.float32([1, 2, 3, 5])).dtype == np.float32 and iqm([1, 2, 3, 5]) == 2.5


def test_chainball_claims_are_given_table_by_table():
    from medoe.analysis.report import ranges, per_table, per_table_markdown
    from medoe.core.paper import paper_data
    rng = np.random.default_rng(3)
    rows = []
    for ts, gap in ((1, 0.2), (2, -0.2), (3, 0.0)):          # MEDoE ahead of STC + BP, behind, level
        for arm, mean in (("medoe", 0.7 + gap), ("bp", 0.7), ("naive", 0.6), ("ippo", 0.4)):
            for k in range(6):
                rows.append(_row(env="chainball", table_seed=ts, arm=arm, run=f"t{ts}-{arm}-{k}", n_tot=100,
                                 normalised_return=mean + (rng.normal(0, 0.3) if ts == 3 else rng.normal(0, 0.01))))
    tables = per_table(rows, {"chainball": 0.9}, paper_data()["claims"])
    got = [tables.verdicts[ts]["cb-medoe-beats-bp"].verdict for ts in (1, 2, 3)]
    assert got == ["reproduced", "contradicted", "inconclusive"]
    text = "\n".join(per_table_markdown(tables, [2]))
    assert "| Chainball: MEDoE beats STC + BP | 1 of 3 | 1 | 1 | 0 | 2: contradicted |" in text
    assert ranges([1, 2, 3, 5, 7, 8]) == "1–3, 5, 7–8"
    assert per_table([r for r in rows if r.table_seed == 1], {}, paper_data()["claims"]) is None


def test_the_chainball_policy_picture_is_table_1_at_a_glance(tmp_path):
    from medoe.analysis.report import policy_picture
    optimal = {"naive": ([10.0] * 11, 48), "medoe": ([90.0] * 11, 48)}
    path = policy_picture(optimal, [100.0 - v for v in [90, 63, 54, 38, 2, 0, 2, 6, 4, 23, 54]],
                          tmp_path / "figure-policy.png")
    from PIL import Image
    width, height = Image.open(path).size
    assert width > height > 0                                # states across, the paper's row and two arms down


def test_export_writes_marl_evals_schema_and_a_tidy_table(tmp_path):
    """marl-eval's documented structure (env / task / algorithm / run / step_K with step_count and one value per
    metric, absolute_metrics the last evaluation), and the long table; bad input names the field."""
    from medoe.analysis.export import LONG_COLUMNS, export
    results = _fake_results(tmp_path)
    path = export(results, "marl-eval")
    data = json.loads(path.read_text())
    assert path.name == "marl-eval.json" and list(data) == ["overcooked"] and list(data["overcooked"]) == ["target"]
    algos = data["overcooked"]["target"]
    assert sorted(algos) == ["ippo", "medoe", "medoe-T--", "naive"] and sorted(algos["medoe"]) == ["run_0", "run_1"]
    run = algos["medoe"]["run_0"]
    steps = [k for k in run if k.startswith("step_")]
    assert len(steps) == 5 and set(run) == {*steps, "absolute_metrics"}
    assert [run[f"step_{i}"]["step_count"] for i in range(5)] == [400 + 100 * t for t in range(5)]   # N_tot
    for entry in [run[s] for s in steps] + [run["absolute_metrics"]]:
        assert set(entry) - {"step_count"} == {"normalised_return", "episode_return"}
        assert all(isinstance(v, list) and len(v) == 1 for k, v in entry.items() if k != "step_count")
    assert run["absolute_metrics"] == {k: v for k, v in run["step_4"].items() if k != "step_count"}
    assert run["step_4"]["episode_return"] == [0.95]                        # the last evaluation's mean
    table = list(csv.DictReader(open(export(results, "csv-long", tmp_path / "out"))))
    assert list(table[0]) == LONG_COLUMNS and len(table) == (6 + 3) * 5 * 2
    assert {r["metric"] for r in table} == {"normalised_return", "episode_return"}
    only = json.loads(export(results, "marl-eval", tmp_path / "two", arms=["naive", "medoe"]).read_text())
    assert sorted(only["overcooked"]["target"]) == ["medoe", "naive"]
    with pytest.raises(ConfigError, match="export --format: got 'xml'; expected one of marl-eval, csv-long"):
        export(results, "xml")
    with pytest.raises(ConfigError, match="export --arms: zz not in these results"):
        export(results, "marl-eval", arms=["zz"])


def test_marl_evals_own_loader_reads_the_export(tmp_path):
    """Where marl-eval imports (PyPI's id-marl-eval pins pandas 1.4.4, which does not build on Python 3.11:
    `pip install --no-deps id-marl-eval colorama` works), its pipeline and rliable matrices read the file."""
    pytest.importorskip("marl_eval")
    from marl_eval.utils.data_processing_utils import create_matrices_for_rliable, data_process_pipeline
    from medoe.analysis.export import export
    path = export(_fake_results(tmp_path), "marl-eval", arms=["naive", "medoe"])
    processed = data_process_pipeline(raw_data=json.loads(path.read_text()), metrics_to_normalize=["episode_return"])
    matrices = create_matrices_for_rliable(data_dictionary=processed, environment_name="overcooked",
                                           metrics_to_normalize=["episode_return"])
    assert matrices[0]["mean_normalised_return"]["medoe"].shape == (2, 1)


def _football_rows(start: float, end: dict) -> list:
    """A football study's evaluations by hand: per arm (``end``: arm -> each run's final normalised return) runs
    that start at ``start`` (N_tot 0 of fine-tuning) and end at N_tot 1,000; the team return is 4 × (2 n - 1),
    the 4v4 target's."""
    rows = []
    for arm, finals in end.items():
        kind = "from scratch" if arm in ("ippo", "mappo", "qmix") else "curriculum"
        for k, final in enumerate(finals):
            for step, value in ((0, start), (500, (start + final) / 2), (1000, final)):
                rows.append(_row(study="football", env="football", arm=arm, kind=kind, run=f"{arm}-{k}", seed=k,
                                 step=step, n_tot=step, normalised_return=value, team_return=4 * (2 * value - 1)))
    return rows


def test_a_report_lists_the_claims_of_the_environments_it_ran(tmp_path):
    from medoe.analysis.report.rows import write_csv
    from medoe.core.paper import claims
    low = [0.02, 0.05, 0.12, 0.04]                      # means below 0.1, one run above it
    write_csv(_football_rows(0.02, {"naive": low, "medoe": [0.03, 0.04, 0.11, 0.02], "bp": low, "ippo": low}),
              tmp_path / "results.csv")
    out = report(tmp_path, render_episodes=False)
    football = [c.id for c in claims() if c.env == "football"]
    assert [e.id for e in out.ledger] == football and len(football) < len(claims())
    text = (tmp_path / "report.md").read_text()
    ledger = text.split("## Claims ledger")[1].split("## Figure 3")[0]
    assert "VMAS: MEDoE does not improve on Naive STC" in ledger
    assert "Chainball:" not in ledger and "Overcooked:" not in ledger
    assert "left out: each study's report lists those of the environments it ran" in ledger
    assert "(chainball, overcooked)" in ledger
    assert "decided only between two arms that learned" in ledger          # the rule, stated under the ledger
    assert json.loads((tmp_path / "report.json").read_text())["ledger"][1]["id"] == "fb-medoe-no-better"
    # two arms that did not learn: not decided, from the rows, with their starts read from the first evaluation
    verdicts = {e.id: e for e in out.ledger}
    assert verdicts["fb-medoe-no-better"].verdict == "not decided at this budget"
    assert "from its start 0.020" in verdicts["fb-medoe-no-better"].why
    assert out.summary[("football", "medoe")].starts == [0.02] * 4
    assert "MEDoE 0.050" in ledger and "**not decided at this budget**" in ledger


def test_an_equivalence_read_from_evaluations_of_two_arms_that_learned_is_reproduced():
    from medoe.analysis.report.ledger import ledger
    from medoe.core.paper import claims
    rows = _football_rows(0.02, {"naive": [0.60, 0.62, 0.58, 0.61], "medoe": [0.61, 0.60, 0.59, 0.62]})
    summary = summarise(rows, levels={"football": 0.75})
    assert summary[("football", "naive")].start == pytest.approx(0.02)
    assert summary[("football", "naive")].to_json()["start"] == pytest.approx(0.02)
    no_better = [c for c in claims() if c.id == "fb-medoe-no-better"]
    assert ledger(summary, no_better)[0].verdict == "reproduced"
    # the same finals from a start at 0.58: the arms did not learn, whatever their finals' closeness
    flat = summarise(_football_rows(0.58, {"naive": [0.60, 0.62, 0.58, 0.61], "medoe": [0.61, 0.60, 0.59, 0.62]}),
                     levels={"football": 0.75})
    assert ledger(flat, no_better)[0].verdict == "not decided at this budget"
