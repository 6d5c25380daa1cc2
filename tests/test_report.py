"""``medoe report``: the tidy table, the statistics against scipy, the figures and the claims ledger's verdicts."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from medoe.cli import main
from medoe.analysis.report import ablation_label, figure3, ledger, read_csv, report, summarise, tidy_rows, welch_ci
from medoe.core.stats import mean_ci95


def test_confidence_intervals_match_scipy():
    rng = np.random.default_rng(0)
    x = rng.normal(0.6, 0.1, 17)
    m, h = mean_ci95(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
    assert np.isclose(m - h, lo) and np.isclose(m + h, hi)
    y = rng.normal(0.5, 0.3, 9)
    d, h = welch_ci(x, y)
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(0.95)
    assert np.isclose(d - h, ci.low) and np.isclose(d + h, ci.high)


def _summary(env, arms):
    return {(env, arm): {"env": env, "arm": arm, "kind": "curriculum", "runs": len(v), "finals": list(v),
                         "final": float(np.mean(v)), "final_ci95": float(mean_ci95(v)[1]),
                         "steps_to_level": reach, "level": 0.9}
            for arm, (v, reach) in arms.items()}


def test_ledger_verdicts_can_come_out_each_way():
    claims = [{"id": "a", "env": "chainball", "claim": "MEDoE beats BP", "section": "s",
               "check": {"kind": "above", "arm": "medoe", "other": "bp"}},
              {"id": "b", "env": "chainball", "claim": "MEDoE solves it", "section": "s",
               "check": {"kind": "at_least", "arm": "medoe", "level": 0.95}},
              {"id": "c", "env": "chainball", "claim": "Naive above scratch", "section": "s",
               "check": {"kind": "above_all", "arm": "naive", "others": ["ippo", "qmix"]}},
              {"id": "d", "env": "overcooked", "claim": "scratch never learns", "section": "s",
               "check": {"kind": "never", "arms": ["ippo"], "level": 0.05}},
              {"id": "e", "env": "chainball", "claim": "faster", "section": "s",
               "check": {"kind": "faster", "arm": "medoe", "others": ["ippo"]}}]
    clear = _summary("chainball", {"medoe": ([0.97, 0.98, 0.99, 0.96], 300_000), "bp": ([0.8, 0.82, 0.79, 0.81], None),
                                   "naive": ([0.7, 0.72, 0.69, 0.71], None), "ippo": ([0.5, 0.55, 0.52, 0.5], None)})
    got = {e["id"]: e["verdict"] for e in ledger(clear, claims)}
    assert got == {"a": "reproduced", "b": "reproduced", "c": "reproduced", "d": "not run at this budget",
                   "e": "reproduced"}
    close = _summary("chainball", {"medoe": ([0.80, 0.85, 0.83, 0.82], None), "bp": ([0.81, 0.84, 0.82, 0.83], None),
                                   "naive": ([0.5, 0.52, 0.49, 0.51], None), "ippo": ([0.5, 0.55, 0.52, 0.5], 500_000)})
    got = {e["id"]: e["verdict"] for e in ledger(close, claims)}
    assert got == {"a": "not reproduced", "b": "not reproduced", "c": "not reproduced",
                   "d": "not run at this budget", "e": "not reproduced"}
    one_run = _summary("chainball", {"medoe": ([0.99], None), "bp": ([0.8, 0.82], None)})
    assert ledger(one_run, claims[:1])[0]["verdict"] == "not run at this budget"      # no CI from one run
    learns = _summary("overcooked", {"ippo": ([0.0, 0.0, 0.3], None)})
    assert ledger(learns, claims[3:4])[0]["verdict"] == "not reproduced"
    assert ledger(_summary("overcooked", {"ippo": ([0.0, 0.01], None)}), claims[3:4])[0]["verdict"] == "reproduced"
    flat = _summary("chainball", {"medoe": ([0.01, 0.05, 0.0], None), "bp": ([0.0, 0.0, 0.02], None)})
    entry = ledger(flat, claims[:1])[0]               # no arm learned: a comparison is no evidence
    assert entry["verdict"] == "not run at this budget" and "nothing learned" in entry["ours"]
    assert ledger(flat, claims[4:5])[0]["verdict"] == "not run at this budget"      # nobody reaches the level


def test_the_ablation_cells_get_the_papers_labels():
    assert ablation_label("medoe-Tak") == "T-α-κ" and ablation_label("medoe-T--") == "T--"
    assert ablation_label("medoe--ak") == "-α-κ"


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
    b_runs = []
    for s in range(3):
        (b_dir / f"run-{s:03d}").mkdir(parents=True)
        (b_dir / f"run-{s:03d}" / "metrics.jsonl").write_text("".join(
            json.dumps({"step": t * 200, "eval/team_return": 0.0, "eval/normalised_return": 0.0}) + "\n"
            for t in range(5)))
        b_runs.append({"name": f"run-{s:03d}", "seed": s})
    summary = lambda runs: {"env": "overcooked", "per_run": runs, "timing": {"train_s": 12.0}}  # noqa: E731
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
    assert summary[("overcooked", "medoe")]["runs"] == 2 and summary[("overcooked", "ippo")]["final"] == 0.0
    assert summary[("overcooked", "medoe")]["steps_to_level"] == 800          # 0.9 first reached at step 400
    # one line per main arm in Figure 3, the ablation cell in Figure 5
    assert figure3(tidy, tmp_path / "f3.png", {"overcooked": 0.9}) == {"overcooked": ["ippo", "medoe", "naive"]}
    assert (results / "figure3.png").stat().st_size > 0 and (results / "figure5-overcooked.png").exists()
    text = (results / "report.md").read_text()
    assert "## Claims ledger" in text and "Overcooked: IPPO and MAPPO from scratch" in text
    assert "| MEDoE | curriculum | 2 |" in text and "| T-- | curriculum | 2 |" in text
    out = report(results)
    verdicts = {e["id"]: e["verdict"] for e in out["ledger"]}
    assert verdicts["oc-medoe-beats-bp"] == "not run at this budget"
    assert verdicts["oc-naive-above-ppo"] == "reproduced"


def test_report_refuses_a_folder_without_results(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no curriculum.json under it" in capsys.readouterr().err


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
    rows = [{"env": "mypkg:make", "arm": arm, "kind": "curriculum", "subtask_steps": 0, "run": f"{arm}{k}",
             "n_tot": step, "team_return": -10.0 + k + step / 1000, "normalised_return": float("nan")}
            for arm in ("naive", "medoe") for k in range(3) for step in (0, 1000)]
    summary = summarise(rows, levels={})
    assert summary[("mypkg:make", "naive")]["metric"] == "team_return"
    assert summary[("mypkg:make", "naive")]["final"] == -8.0           # mean of -9, -8, -7
    assert "no environment here has a normalised return" in aggregate_iqm(summary)
