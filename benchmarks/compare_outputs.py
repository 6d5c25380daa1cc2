"""Same config and seed, same bytes: run a fixed set of short jobs, then compare two such folders file by file.

    python benchmarks/compare_outputs.py run OUT          # the jobs below, into OUT (about 4 minutes here)
    python benchmarks/compare_outputs.py diff BEFORE AFTER
    python benchmarks/compare_outputs.py diff BEFORE AFTER --added schema   # keys AFTER gained on purpose

For a change that must not change behaviour (a refactor): run it on the code before (a worktree of the old
commit: ``git worktree add /tmp/before COMMIT``, then that checkout's script with ``PYTHONPATH=/tmp/before/src``)
and after, then ``diff``. The jobs: the Chainball quick reproduction (zoo weights and experience buffers, the
DoE classifiers, every run's metrics, the report's CSV), short Overcooked IPPO and MAPPO runs, a Chainball
QMIX run, VMAS football smoke runs (IPPO on the JAX and the vmas backend, QMIX on both) and a PettingZoo
(MPE) run.

What is compared, and how:

* ``*.jsonl``, ``*.csv``, ``*.yaml``, ``*.txt``: byte for byte, the folder's own path read as ``<out>``;
* ``*.json``: as data, without the keys that record when, where and how fast (``TIMING_KEYS``), the folder's
  own path read as ``<out>``;
* ``*.npz``, ``*.safetensors``: every array's dtype, shape and bytes, and the metadata without timing keys
  (an ``.npz`` is a zip whose entries carry the time they were written);
* not compared, but listed: TensorBoard event files (they hold wall-clock times), plots (``*.png``), Markdown
  reports (their timing lines), lock files.

Exit 0 when every compared file matches and both folders hold the same files, 1 otherwise (each difference
listed).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

#: keys dropped from JSON records before comparing: when, where and how fast something ran, and which checkout
#: wrote it (a record's ``provenance``: ``commit``, ``dirty``; before and after are other commits by design)
TIMING_KEYS = {"timing", "machine", "machine_per_shard", "wall", "walls", "wall_s", "seconds", "elapsed_s",
               "compile_s", "train_s", "started", "finished", "written", "created", "host", "pid", "time",
               "duration_s", "estimates", "estimated_s", "measured", "ray_task_id", "commit", "dirty"}
SKIPPED_SUFFIXES = (".png", ".md", ".lock", ".pyc")
#: keys a JSON record may gain on purpose (``diff --added schema``): ignored where only the AFTER side has them,
#: and counted. ``schema``: the records' version (``core.records``, issue 25)
ADDED: set[str] = set()

ROOT = Path(__file__).resolve().parents[1]


def jobs(out: Path) -> list[list[str]]:
    m = [sys.executable, "-m", "medoe"]
    common = ["--progress", "off"]
    return [
        [*m, "reproduce", "chainball", "--budget", "quick", "--out", str(out / "chainball-quick"), "--no-estimate",
         *common],
        [*m, "train", "configs/overcooked/ippo.yaml", "seeds=2", "total_steps=4096", "eval.period=2048",
         "eval.episodes=4", "checkpoint.period=2048", "log.tensorboard=false", "--out", str(out / "overcooked-ippo"),
         *common],
        [*m, "train", "configs/overcooked/mappo.yaml", "seeds=2", "total_steps=4096", "eval.period=2048",
         "eval.episodes=4", "checkpoint.period=2048", "log.tensorboard=false", "--out", str(out / "overcooked-mappo"),
         *common],
        [*m, "train", "configs/chainball/qmix.yaml", "seeds=2", "total_steps=14400", "eval.period=7200",
         "eval.episodes=8", "checkpoint.period=7200", "log.tensorboard=false", "--out", str(out / "chainball-qmix"),
         *common],
        [*m, "train", "configs/football/attack.yaml", "seeds=2", "algo.n_envs=8", "algo.n_steps=16",
         "algo.actor.hidden=[32]", "algo.critic.hidden=[32]", "total_steps=256", "eval.period=128",
         "eval.episodes=2", "checkpoint.period=128", "log.tensorboard=false", "--out", str(out / "football-smoke"),
         *common],
        # football, the host-stepped way (the vmas backend: the one HostStepper, PPO and QMIX) and QMIX on the JAX one
        [*m, "train", "configs/football/attack.yaml", "env.backend=vmas", "seeds=2", "algo.n_envs=8",
         "algo.n_steps=16", "algo.actor.hidden=[32]", "algo.critic.hidden=[32]", "total_steps=256",
         "eval.period=128", "eval.episodes=2", "checkpoint.period=128", "log.tensorboard=false",
         "--out", str(out / "football-vmas-smoke"), *common],
        [*m, "train", "configs/football/qmix.yaml", "seeds=2", "algo.n_envs=4", "algo.n_steps=64",
         "algo.buffer_episodes=8", "algo.batch_episodes=4", "algo.train_steps=2", "algo.agent.hidden=[32]", "algo.hypernet_embed=16", "total_steps=512",
         "eval.period=256", "eval.episodes=2", "checkpoint.period=256", "log.tensorboard=false",
         "--out", str(out / "football-qmix-smoke"), *common],
        [*m, "train", "configs/football/qmix.yaml", "env.backend=vmas", "seeds=2", "algo.n_envs=4", "algo.n_steps=64",
         "algo.buffer_episodes=8", "algo.batch_episodes=4", "algo.train_steps=2", "algo.agent.hidden=[32]", "algo.hypernet_embed=16",
         "total_steps=512", "eval.period=256", "eval.episodes=2", "checkpoint.period=256",
         "log.tensorboard=false", "--out", str(out / "football-vmas-qmix-smoke"), *common],
        [*m, "train", "configs/mpe-pettingzoo/ippo.yaml", "seeds=2", "total_steps=2048", "eval.period=1024",
         "eval.episodes=4", "checkpoint.period=1024", "log.tensorboard=false", "--out", str(out / "pettingzoo-mpe"),
         *common],
    ]


def run(out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "MEDOE_CACHE_DIR": os.environ.get("MEDOE_CACHE_DIR", str(out / ".cache"))}
    for cmd in jobs(out):
        print("+", " ".join(cmd[2:]), flush=True)
        done = subprocess.run(cmd, cwd=ROOT, env=env)
        if done.returncode:
            print(f"job failed (exit {done.returncode}): {' '.join(cmd)}", file=sys.stderr)
            return done.returncode
    return 0


_ROOT = [""]          # the folder being read: paths inside records are compared relative to it


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in TIMING_KEYS}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    if isinstance(x, str) and _ROOT[0]:
        return x.replace(_ROOT[0], "<out>")
    return x


def _arrays(path: Path) -> dict:
    """name -> (dtype, shape, bytes) of an .npz or .safetensors file's arrays; its JSON metadata without timing."""
    import numpy as np
    if path.suffix == ".safetensors":
        from safetensors.numpy import load_file
        data = load_file(str(path))
        with open(path, "rb") as f:
            n = int.from_bytes(f.read(8), "little")
            header = json.loads(f.read(n))
        meta = _strip(header.get("__metadata__", {}))
        return {"__meta__": meta, **{k: (str(v.dtype), v.shape, v.tobytes()) for k, v in data.items()}}
    out = {}
    with zipfile.ZipFile(path) as z:
        for name in sorted(z.namelist()):
            raw = z.read(name)
            if name.endswith(".json"):
                out[name] = _strip(json.loads(raw))
            else:
                import io
                a = np.load(io.BytesIO(raw), allow_pickle=False)
                out[name] = (str(a.dtype), a.shape, a.tobytes())
    return out


def _read(path: Path, root: Path):
    _ROOT[0] = str(root.resolve())
    try:
        if path.suffix == ".json":
            return _strip(json.loads(path.read_text()))
        if path.suffix in (".npz", ".safetensors"):
            return _arrays(path)
        return path.read_bytes().replace(str(root.resolve()).encode(), b"<out>")
    finally:
        _ROOT[0] = ""


def _compared(relative: str) -> bool:
    parts = Path(relative).parts
    return not ("tensorboard" in parts or "events.out.tfevents" in relative or relative.endswith(SKIPPED_SUFFIXES))


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and ".cache" not in p.parts}


def diff(before: Path, after: Path) -> int:
    fa, fb = _files(before), _files(after)
    skipped = len({f for f in fa | fb if not _compared(f)})
    fa, fb = {f for f in fa if _compared(f)}, {f for f in fb if _compared(f)}
    problems = [f"only in {before}: {f}" for f in sorted(fa - fb)] + [f"only in {after}: {f}" for f in sorted(fb - fa)]
    compared, gained = 0, 0
    for f in sorted(fa & fb):
        compared += 1
        a, b = _read(before / f, before), _read(after / f, after)
        if ADDED and f.endswith(".json"):
            b, dropped = _without_added(a, b)
            gained += dropped > 0
        if a != b:
            problems.append(f"differs: {f}")
    for p in problems:
        print(p)
    print(f"{compared} files compared, {len(problems)} difference(s); {skipped} not compared (TensorBoard events, "
          f"plots, Markdown, locks)" + (f"; {gained} JSON file(s) gained {', '.join(sorted(ADDED))}" if ADDED else ""))
    return 1 if problems else 0


def _without_added(before, after):
    """``after`` less the ``ADDED`` keys of its objects whose counterpart in ``before`` lacks them (a key the
    BEFORE side has too is compared as any other), and how many were dropped."""
    if isinstance(after, dict):
        old = before if isinstance(before, dict) else {}
        out, dropped = {}, 0
        for k, v in after.items():
            if k in ADDED and k not in old:
                dropped += 1
                continue
            out[k], n = _without_added(old.get(k), v)
            dropped += n
        return out, dropped
    if isinstance(after, list):
        old = before if isinstance(before, list) else []
        pairs = [_without_added(old[i] if i < len(old) else None, v) for i, v in enumerate(after)]
        return [v for v, _ in pairs], sum(n for _, n in pairs)
    return after, 0


def main() -> int:
    if len(sys.argv) == 3 and sys.argv[1] == "run":
        return run(Path(sys.argv[2]).resolve())
    if len(sys.argv) in (4, 6) and sys.argv[1] == "diff":
        if len(sys.argv) == 6:
            if sys.argv[4] != "--added":
                print(__doc__, file=sys.stderr)
                return 2
            ADDED.update(sys.argv[5].split(","))
        return diff(Path(sys.argv[2]), Path(sys.argv[3]))
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
