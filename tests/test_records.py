"""The typed records (summary.json, stage.json, curriculum.json) and the curve helpers: fast, no training."""

import json

import numpy as np
import pytest

from medoe.core.config import ConfigError
from medoe.core.curves import align, eval_curve, last_k_mean, mean_curve, run_mean, steps_to_level
from medoe.core.records import (CurriculumRecord, StageRecord, SummaryRecord, read_curriculum, read_stage,
                                read_summary)
from medoe.core.stats import mean_ci95

SUMMARY = {"name": "toy", "env": "chainball-att", "algo": "ippo", "steps_per_run": 1000, "runs": 2,
           "return_bounds": None, "final": {"metric": "eval/team_return", "mean": 0.5, "ci95": 0.1},
           "timing": {"compile_s": 1.0, "train_s": 2.0, "env_steps_per_s": 1000.0, "loop": None},
           "per_run": [{"name": "run-000", "seed": 0, "hyper": {}, "eval/team_return": 0.4},
                       {"name": "run-001", "seed": 1, "hyper": {}, "eval/team_return": 0.6}],
           "machine": {"cpu": "x"}}
STAGE = {"label": "toy-finetune", "arms": [{"name": "naive"}], "teams": ["a+b"], "team_members": [["t/a", "t/b"]],
         "team_mappings": [[{"ref": "t/a", "mapping": {"x": "y"}}]], "seeds": 1, "classifiers": [],
         "classifier_warnings": [{"message": "at chance"}], "profile": "paper", "switches": []}
CURRICULUM = {"name": "toy", "profile": "paper", "switches": [], "stages": [{"stage": "att", "teams": ["t/a"],
              "dir": "d", "steps": 10}], "finetune": {"label": "toy-finetune", "dir": "f", "arms": ["naive"],
              "teams": ["a+b"], "summary": SUMMARY, "offset_steps": 10, "classifier_warnings": []},
              "baselines": [{"label": "ippo", "dir": "b", "summary": SUMMARY}], "source_steps": 10, "wall_s": 3.5}


@pytest.mark.parametrize("cls, read, data, schema", [
    (SummaryRecord, read_summary, SUMMARY, "medoe.summary/1"), (StageRecord, read_stage, STAGE, "medoe.stage/1"),
    (CurriculumRecord, read_curriculum, CURRICULUM, "medoe.curriculum/1")])
def test_a_record_round_trips_and_writes_todays_keys_then_its_schema(tmp_path, cls, read, data, schema):
    record = read(data)                                    # written before records were versioned: version 1
    assert isinstance(record, cls)
    written = record.to_json()
    assert list(written) == [*data, "schema"] and written["schema"] == schema
    if cls is CurriculumRecord:       # its nested summaries, written without a schema then, gain theirs
        stamped = {**SUMMARY, "schema": "medoe.summary/1"}
        data = {**data, "finetune": {**data["finetune"], "summary": stamped},
                "baselines": [{**b, "summary": stamped} for b in data["baselines"]]}
    assert {k: v for k, v in written.items() if k != "schema"} == data
    path = tmp_path / cls.FILE
    path.write_text(json.dumps(written))
    # read from a file, a curriculum's folders are resolved against the record's own folder
    on_disk = record if cls is not CurriculumRecord else record.with_dirs(lambda d: str(tmp_path / d))
    assert read(path) == on_disk and read(tmp_path) == on_disk and read(record) is record


def test_optional_keys_are_written_only_when_set_and_unknown_keys_are_kept():
    summary = read_summary({**SUMMARY, "per_point": [{"hyper": {}}], "from_the_future": 1})
    assert summary.per_point == [{"hyper": {}}] and summary.extra == {"from_the_future": 1}
    assert list(summary.to_json())[-3:] == ["per_point", "from_the_future", "schema"]
    assert "per_point" not in read_summary(SUMMARY).to_json()
    old = read_stage({k: v for k, v in STAGE.items() if k not in ("team_mappings", "classifier_warnings")})
    assert old.team_mappings is None and old.classifier_warnings == []
    assert "team_mappings" not in old.to_json()


def test_a_newer_or_foreign_schema_is_refused_naming_the_file_and_the_field(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps({**SUMMARY, "schema": "medoe.summary/9"}))
    with pytest.raises(ConfigError, match=r"summary\.json: field 'schema' is 'medoe.summary/9'.*medoe\.summary/1"):
        read_summary(path)
    with pytest.raises(ConfigError, match="field 'schema'"):
        read_stage({**STAGE, "schema": "medoe.summary/1"})
    with pytest.raises(ConfigError, match="lacks 'per_run'"):
        read_summary({k: v for k, v in SUMMARY.items() if k != "per_run"})


def test_a_truncated_record_or_checkpoint_is_one_line_naming_the_file(tmp_path):
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(SUMMARY)[:40])                      # a write cut short
    with pytest.raises(ConfigError) as raised:
        read_summary(tmp_path)
    assert "\n" not in str(raised.value) and str(raised.value).startswith(f"{path}: not a readable summary.json")
    from medoe.core.io import save_pytree
    from medoe.train.checkpoints import load_checkpoint
    folder = tmp_path / "run" / "checkpoints"
    folder.mkdir(parents=True)
    save_pytree(folder / "update-000000001.npz", {"w": np.ones(3)})
    save_pytree(folder / "update-000000002.npz", {"w": np.zeros(3)})
    (folder / "update-000000002.npz").write_bytes((folder / "update-000000002.npz").read_bytes()[:30])
    with pytest.warns(UserWarning, match=r"skipped the damaged checkpoint\(s\) update-000000002\.npz"):
        update, tree = load_checkpoint(tmp_path / "run")          # the newest readable one, the damaged one named
    assert update == 1 and np.array_equal(tree["w"], np.ones(3))
    (folder / "update-000000001.npz").write_bytes(b"PK")
    damaged = r"every checkpoint is damaged: update-000000002\.npz \(BadZipFile.*; update-000000001\.npz"
    with pytest.raises(ConfigError, match=damaged):
        load_checkpoint(tmp_path / "run")


def test_steps_to_level_and_the_mean_curves():
    assert steps_to_level([10, 20, 30], [0.1, 0.9, 0.95], 0.9) == 20
    assert steps_to_level(np.array([10, 20]), np.array([0.1, 0.2]), 0.9) is None
    assert isinstance(steps_to_level(np.array([10]), np.array([1.0]), 0.9), int)
    values = np.array([[0.0, 0.5, 1.0], [0.2, 0.7, 1.0]])
    mean, ci = mean_curve(values)
    assert np.allclose(mean, [0.1, 0.6, 1.0]) and ci[2] == 0.0
    assert ci[0] == mean_ci95(values[:, 0])[1]
    assert np.allclose(run_mean(values), mean)
    # each keeps its own sum: column by column (pairwise) and run after run; both as before
    many = np.random.default_rng(0).random((48, 5))
    assert [m for m in mean_curve(many)[0]] == [many[:, j].mean() for j in range(5)]
    assert (run_mean(many) == many.mean(axis=0)).all()
    assert mean_curve(np.zeros((2, 0)))[0].size == 0
    steps, aligned = align([([0, 10, 20], [1.0, 2.0, 3.0]), ([0, 10], [3.0, 4.0])])
    assert steps.tolist() == [0, 10] and aligned.tolist() == [[1.0, 2.0], [3.0, 4.0]]
    assert last_k_mean([1.0, 2.0, 3.0, 5.0], 2) == 4.0 and last_k_mean([1.0, 2.0, 3.0]) == 2.0


def test_a_runs_evaluation_curve_is_read_from_its_metrics(tmp_path):
    rows = [{"step": 0, "train/loss": 1.0}, {"step": 5, "eval/team_return": 1.0},
            {"step": 10, "eval/team_return": 2.0, "eval/normalised_return": 0.5}]
    (tmp_path / "metrics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    assert eval_curve(tmp_path) == ([10], [0.5])                  # the normalised return where there is one
    assert eval_curve(tmp_path, "eval/team_return") == ([5, 10], [1.0, 2.0])
