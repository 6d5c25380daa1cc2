"""The football curriculum (configs/football/curriculum.yaml) on the jax backend's compiled loop: drill teams go into
the zoo with experience buffers, target teams take LB, RB from a defence team and LF, RF from an attack team,
and the fine-tuning arms (MEDoE with its classifiers) run; and the file's named budgets."""

import json
from pathlib import Path

import numpy as np
import pytest

from medoe import zoo as zoo_lib
from medoe.core.config import ConfigError
from medoe.curriculum import Curriculum, load_curriculum

ROOT = Path(__file__).resolve().parents[1]
CURRICULUM = ROOT / "configs/football/curriculum.yaml"
TINY = ["task_overrides=[algo.n_envs=4, algo.n_steps=8, 'algo.actor.hidden=[16]', 'algo.critic.hidden=[16]', "
        "env.max_steps=24, eval.episodes=2, algo.experience.size=64, log.progress=off, log.tensorboard=false]",
        "sources.0.seeds=1", "sources.1.seeds=1", "sources.0.overrides=[total_steps=64, eval.period=32]",
        "sources.1.overrides=[total_steps=64, eval.period=32]", "finetune.arms=[naive, medoe]",
        "finetune.overrides=[total_steps=64, eval.period=32, checkpoint.period=32]", "baselines=[]"]


@pytest.mark.slow     # ~60 s; curricula: test_curriculum.py
def test_football_curriculum_runs_end_to_end(tmp_path):
    cfg, base = load_curriculum(CURRICULUM, TINY)
    cfg.zoo, cfg.out_dir = str(tmp_path / "zoo"), str(tmp_path / "runs")
    record = Curriculum(cfg, base, log=lambda *_: None).run()

    # one defence and one attack team in the zoo, each with its agents' experience
    defence, attack = (s.teams for s in record.stages)
    assert defence[0].startswith("football-defence/") and attack[0].startswith("football-attack/")
    for ref, agents in ((defence[0], ["LB", "RB"]), (attack[0], ["LF", "RF"])):
        entry = zoo_lib.load_team(cfg.zoo, ref)
        assert sorted(entry.agents) == agents
        for agent in agents:
            exp = entry.agents[agent].experience
            assert exp.shape[1] == 36 and 0 < len(exp) <= 64 and np.isfinite(exp).all()

    # the target team: LB, RB from the defence team and LF, RF from the attack team, fine-tuned with both arms
    ft = record.finetune
    assert ft.arms == ["naive", "medoe"] and len(ft.teams) == 1
    population = json.loads((Path(ft.dir) / "population.json").read_text())
    assert [r["labels"]["arm"] for r in population["runs"]] == ["naive", "medoe"]
    assert ft.summary.env == "football" and ft.summary.runs == 2
    start = json.loads((Path(ft.dir) / "stage.json").read_text())
    assert start["team_mappings"]
    assert (Path(cfg.out_dir) / cfg.name / "curves.png").is_file()


def test_named_budgets_and_task_overrides():
    paper, _ = load_curriculum(CURRICULUM)
    assert paper.budget == "paper" and paper.task_overrides == []
    assert [s.seeds for s in paper.sources] == [4, 4] and [b.seeds for b in paper.baselines] == [8, 8, 8]
    quick, _ = load_curriculum(CURRICULUM, ["budget=quick", "sources.1.seeds=3"])
    assert [s.seeds for s in quick.sources] == [2, 3]          # the command line wins over the budget set
    assert "algo.n_epochs=2" in quick.task_overrides and [b.name for b in quick.baselines] == ["ippo", "mappo"]
    with pytest.raises(ConfigError, match="budget: got 'fast'; expected paper or one of this file's budgets: quick"):
        load_curriculum(CURRICULUM, ["budget=fast"])
