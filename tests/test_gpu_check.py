"""The GPU check's offline path (benchmarks/gpu_check.sh): on a stand-in for the borrowed GPU machine's
interpreter (this one's packages less those the machine lacks, benchmarks/simulate_gpu_machine.py), the check
installs the missing ones from the wheel folder with every registry out of reach, runs medoe from the checkout,
and stops with a clear message when a requirement is neither installed nor carried."""

import importlib.util
import json
import os
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
gpu_env = importlib.import_module("gpu_env")
simulate = importlib.import_module("simulate_gpu_machine")


def _names(path: Path) -> set[str]:
    words = []
    for line in path.read_text().splitlines():
        words += line.split("#", 1)[0].split()
    return {gpu_env.norm(w.split("==")[0]) for w in words}


def test_the_machine_lacks_only_what_the_wheel_folder_carries():
    machine = _names(ROOT / "benchmarks" / "gpu_machine_packages.txt")
    carried = _names(ROOT / "benchmarks" / "gpu_wheels.txt")
    assert "jax" in machine and not {"torch", "vmas"} & carried       # football runs on JAX there
    todo = list(gpu_env.requirements())
    for name in carried:                       # the carried distributions' own requirements, as installed here
        todo += metadata.requires(name) or []
    missing = set()
    for req in todo:
        if "extra ==" in req or not gpu_env.applies(req):
            continue
        name = gpu_env.norm(gpu_env.split(req)[0])
        if name not in machine and name not in carried:
            missing.add(name)
    assert not missing, f"neither on the GPU machine nor in benchmarks/gpu_wheels.txt: {sorted(missing)}"
    assert not machine & carried, f"carried although the machine has them: {sorted(machine & carried)}"


@pytest.fixture(scope="module")
def wheel_folder(tmp_path_factory):
    """The prepared wheel folder: MEDOE_GPU_WHEELS, else this checkout's .whl when complete, else prepared now
    (benchmarks/prepare_gpu_wheels.sh: needs PyPI, as the install does)."""
    expected = len(_names(ROOT / "benchmarks" / "gpu_wheels.txt"))
    for candidate in (os.environ.get("MEDOE_GPU_WHEELS"), ROOT / ".whl"):
        if candidate and len(list(Path(candidate).glob("*.whl"))) == expected:
            return Path(candidate)
    folder = tmp_path_factory.mktemp("wheels")
    done = subprocess.run(["bash", str(ROOT / "benchmarks" / "prepare_gpu_wheels.sh"), str(folder)],
                          capture_output=True, text=True, env={**os.environ, "PYTHON": sys.executable})
    assert done.returncode == 0, f"prepare_gpu_wheels.sh failed (it needs PyPI; or set MEDOE_GPU_WHEELS):\n" \
                                 f"{done.stdout}\n{done.stderr}"
    return folder


@pytest.fixture(scope="module")
def machine(tmp_path_factory):
    return simulate.make(tmp_path_factory.mktemp("machine") / "venv")


def _check(machine, wheels, out, site, *args):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PIP_", "PYTHONPATH"))}
    env.update(PYTHON=str(machine), MEDOE_GPU_SITE=str(site))
    return subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu_check.sh"), "--device", "cpu", "--quick",
                           "--wheels", str(wheels), "--out", str(out), *args],
                          capture_output=True, text=True, env=env, timeout=600)


@pytest.mark.slow      # 34 s; the machine's missing packages and the carried wheels: the first test; the refusals below
def test_the_check_installs_what_is_missing_offline_and_runs_medoe_from_the_checkout(machine, wheel_folder,
                                                                                    tmp_path):
    probe = subprocess.run([str(machine), "-c", "import importlib.util as u; print([m for m in "
                            "('jax', 'torch', 'vmas', 'pettingzoo', 'medoe') if u.find_spec(m)])"],
                           capture_output=True, text=True, cwd=tmp_path)
    assert probe.stdout.strip() == "['jax', 'torch']", probe          # the stand-in lacks what the machine lacks
    done = _check(machine, wheel_folder, tmp_path / "out", tmp_path / "site", "--sections", "compat")
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    record = json.loads((tmp_path / "out" / "environment.json").read_text())
    carried = sorted(p.name for p in wheel_folder.glob("*.whl"))
    assert sorted(record["installed_from_wheels"]) == carried
    assert re.search(rf"installing {len(carried)} wheel\(s\) offline", log)
    versions = record["versions"]
    assert versions["pettingzoo"] == "1.28.0" and versions["jax"] == metadata.version("jax")
    assert versions["medoe"].startswith("checkout")
    assert record["requirements"]["jax"]["from"] == "this interpreter"
    result = json.loads((tmp_path / "out" / "gpu-check.json").read_text())
    assert "failed" not in result["sections"]["compat"], result["sections"]["compat"]
    assert (tmp_path / "out" / "gpu-check.md").read_text().startswith("# medoe GPU check")
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [
        "environment.json", "gpu-check.json", "gpu-check.md", "log.txt"]


def test_the_check_stops_at_once_naming_a_requirement_it_cannot_install(machine, tmp_path):
    empty = tmp_path / "no-wheels"
    empty.mkdir()
    done = _check(machine, empty, tmp_path / "out", tmp_path / "site")
    assert done.returncode == 3
    log = done.stdout + done.stderr
    assert "stopped before any measurement" in log and re.search(r"\S+ \(needed by medoe\) is not installed", log)
    assert "prepare_gpu_wheels.sh" in log
    assert not (tmp_path / "out" / "gpu-check.json").exists()


@pytest.mark.slow
def test_the_quick_check_runs_every_section_on_the_cpu(machine, wheel_folder, tmp_path):
    done = _check(machine, wheel_folder, tmp_path / "out", tmp_path / "site")
    assert done.returncode == 0, done.stdout + done.stderr
    result = json.loads((tmp_path / "out" / "gpu-check.json").read_text())
    for name, section in result["sections"].items():
        assert "failed" not in section and "skipped" not in section, (name, section)
    assert result["sections"]["agreement"]["chainball"]["max_abs_actor_difference"] == 0.0   # CPU against CPU
    assert len(list((tmp_path / "out").iterdir())) == 6


def _study(machine, wheels, out, site, *args, limit="50", calibration="0"):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PIP_", "PYTHONPATH"))}
    env.update(PYTHON=str(machine), MEDOE_GPU_SITE=str(site), MEDOE_CALIBRATION_S=calibration,
               MEDOE_CACHE_DIR=str(out.parent / "cache"))
    return subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu_study.sh"), *args, "--device", "cpu",
                           "--wheels", str(wheels), "--out", str(out), "--limit-s", limit],
                          capture_output=True, text=True, env=env, timeout=600)


def test_the_gpu_study_stops_before_any_work_without_its_wheels(machine, tmp_path):
    empty = tmp_path / "no-wheels"
    empty.mkdir()
    done = _study(machine, empty, tmp_path / "out", tmp_path / "site", "overcooked", "--budget", "quick")
    assert done.returncode == 3
    log = done.stdout + done.stderr
    assert "gpu study: stopped before any work" in log and re.search(r"\S+ \(needed by medoe\) is not installed", log)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["log.txt"]


def test_the_gpu_study_runs_offline_and_stops_cleanly_at_its_limit(machine, wheel_folder, tmp_path):
    # 5 s of work (a 50 s limit less the report's 45 s), nothing timed: the first step is started and stopped at
    # the limit (or, where the set-up took longer, not started), and every step is named as not reached, in the
    # ledger's order, for a second call
    done = _study(machine, wheel_folder, tmp_path / "out", tmp_path / "site", "overcooked", "--budget", "quick")
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == ["environment.json", "log.txt", "plan.txt"] and len(files) <= 8
    plan = (tmp_path / "out" / "plan.txt").read_text()
    assert "steps, in the order the claims ledger needs them: finetune, forgetting, baseline:" in plan
    assert "reached: none" in plan               # started and stopped, or (on a loaded machine) not started
    assert "step finetune: not estimated" in plan or "step finetune: no time left" in plan
    assert ("not reached: finetune, forgetting, baseline:ippo, baseline:mappo, ablation (a second call: --steps "
            "finetune,forgetting,baseline:ippo,baseline:mappo,ablation)") in plan
    assert "nothing to report" in plan


@pytest.mark.slow
def test_the_gpu_study_trains_what_fits_and_reports_it(machine, wheel_folder, tmp_path):
    done = _study(machine, wheel_folder, tmp_path / "out", tmp_path / "site", "chainball", "--budget", "quick",
                  limit="240", calibration="20")
    log = done.stdout + done.stderr
    assert done.returncode == 0, log
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert {"report.md", "figure3.png", "results.csv.gz", "plan.txt", "log.txt", "environment.json"} <= set(files)
    assert len(files) <= 8
    plan = (tmp_path / "out" / "plan.txt").read_text()
    assert "step finetune: done in" in plan and "## Claims ledger" in (tmp_path / "out" / "report.md").read_text()
