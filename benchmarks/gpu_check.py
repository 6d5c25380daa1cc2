"""The GPU check: what medoe does on one GPU, and what the paper's Overcooked and football studies would cost
there. Run it through ``benchmarks/gpu_check.sh`` (which makes the interpreter ready offline first); nothing here
is a test: numbers are printed and written, not asserted.

Sections, in order (each skipped, and said so, when the time left (``--budget-s``) is less than it needs):

``compat``      medoe's modules import and one update of a tabular and an MLP population runs on the device;
                the check stops here, with the error, at the first incompatibility (a newer JAX, say).
``matmul``      the device's float32 matrix-product rate, at a large square size and at the Overcooked learner's
                own layer shapes (batched over 2 agents x P runs), at JAX's default precision (TF32 on Ampere
                and Hopper GPUs) and at ``highest`` (true float32).
``overcooked_env``  raw Overcooked env-steps/s (random joint actions, auto-reset, observations computed).
``overcooked_ppo``  IPPO at the paper's Overcooked settings (MLP [256, 128], 32 envs per run, 16 steps, 16
                epochs) as populations of P = 1, 16, 48 runs: env-steps/s, useful TFLOP/s against the measured
                matmul rates, and where the wall time went (the compiled chunks, evaluation, checkpoints, the
                host's own work between chunks), projected onto the paper's fine-tuning stage.
``plans``       ``medoe reproduce overcooked --plan --device DEVICE`` and ``... football ...``: every stage's
                projected wall time on this machine, calibrated here, and whether the Overcooked study fits one
                borrowed call of about 10 minutes, and how many resumable steps of ``gpu_study.sh`` each
                study needs (``--quick``: the curricula's quick budget).
``football``    VMAS football on the jax backend (no torch or vmas): the compiled 4v4 env's raw env-steps/s at
                4,096 environments, and PPO training env-steps/s on the attack drill at the paper's settings.
``chainball``   a tabular Chainball IPPO population (256 runs).
``agreement``   the same short Chainball and Overcooked runs on the CPU and on the device: the largest parameter
                difference (XLA's CPU and GPU kernels round differently: close, not identical).

Writes into ``--out`` (the shell script adds ``environment.json`` and ``log.txt``): ``gpu-check.json`` (every
number), ``gpu-check.md`` (the same as tables), ``plan-overcooked.txt``, ``plan-football.txt``: six files.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))        # medoe from the checkout (gpu_check.sh sets PYTHONPATH too)

from medoe.core.io import write_text  # noqa: E402  (atomic, as every file medoe writes)

#: seconds each section is expected to need at most (full, quick): it is skipped when less time is left
NEEDS = {"compat": (90, 40), "matmul": (40, 15), "overcooked_env": (40, 10), "overcooked_ppo": (150, 40),
         "football": (70, 30), "chainball": (40, 15), "agreement": (60, 25), "plans": (150, 40)}
#: calibration seconds of each plan (full, quick): MEDOE_CALIBRATION_S; quick plans the curricula's quick budget
PLAN_CALIBRATION = {"overcooked": (100, 10), "football": (60, 10)}
#: one resumable step of ``benchmarks/gpu_study.sh`` (its default --limit-s): a borrowed call less the set-up
STUDY_STEP_S = 570
BORROWED_CALL_S = 600      # one call of the borrowed GPU machine: at most 10 minutes


def say(text: str) -> None:
    print(text, flush=True)


class Check:
    """The sections, their time budget, and the result files (rewritten after every section)."""

    def __init__(self, args, device):
        self.args, self.device, self.quick = args, device, args.quick
        self.out = Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.t0 = time.perf_counter()
        self.budget = args.budget_s or (170 if self.quick else 460)
        env_file = self.out / "environment.json"
        self.results = {"started": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "device_arg": args.device,
                        "quick": self.quick, "budget_s": self.budget,
                        "environment": json.loads(env_file.read_text()) if env_file.exists() else None,
                        "sections": {}}
        self.work = Path(tempfile.mkdtemp(prefix="medoe-gpu-check-"))

    def left(self) -> float:
        return self.budget - (time.perf_counter() - self.t0)

    def run(self, name: str, fn) -> dict | None:
        need = NEEDS[name][1 if self.quick else 0]
        if self.args.sections and name not in self.args.sections:
            return None
        if self.left() < need:
            say(f"[{name}] skipped: {self.left():.0f} s left of the {self.budget:.0f} s budget, it needs ~{need} s")
            self.results["sections"][name] = {"skipped": f"out of time ({self.left():.0f} s left, needs ~{need} s)"}
            self.write()
            return None
        t = time.perf_counter()
        try:
            result = fn()
            result["wall_s"] = round(time.perf_counter() - t, 1)
        except Exception as err:             # report and go on: the other sections still tell something
            traceback.print_exc()
            result = {"failed": f"{type(err).__name__}: {str(err)[:400]}", "wall_s": round(time.perf_counter() - t, 1)}
            say(f"[{name}] failed: {result['failed']}")
        self.results["sections"][name] = result
        self.write()
        return result

    def write(self) -> None:
        self.results["elapsed_s"] = round(time.perf_counter() - self.t0, 1)
        write_text(self.out / "gpu-check.json", json.dumps(self.results, indent=2, default=str) + "\n")
        write_text(self.out / "gpu-check.md", markdown(self.results))


# ---- helpers ---------------------------------------------------------------------------------------------------
def train(config: str, overrides: list[str], out: Path):
    """(summary, trainer) of a short run of ``config`` with evaluation and checkpoints at the end only."""
    from medoe.train.config import load_config
    from medoe.train.trainers import make_trainer
    cfg = load_config(ROOT / "configs" / config, ["log.progress=off", "log.tensorboard=false", "eval.at_start=false",
                                                  "eval.period=0", "checkpoint.period=0", *overrides])
    trainer = make_trainer(cfg, out, progress="off")
    return trainer.run(), trainer


def rate_of(summary: dict) -> float:
    t = summary.timing
    return t.get("training_env_steps_per_s") or t["env_steps_per_s"]


# ---- sections --------------------------------------------------------------------------------------------------
def compat(check: Check) -> dict:
    """Import every module of medoe, then one update of a tabular and an MLP population on the device."""
    import importlib
    import pkgutil

    import jax

    import medoe
    names = sorted(m.name for m in pkgutil.walk_packages(medoe.__path__, "medoe."))
    skipped = []
    for name in names:
        if name.endswith("__main__"):
            continue
        try:
            importlib.import_module(name)
        except ImportError as err:          # an optional extra (Ray, JaxMARL, mpe2) absent here: said, not fatal
            missing = getattr(err, "name", None) or ""
            if missing.split(".")[0] in ("ray", "jaxmarl", "mpe2", "rliable", "arch", "pandas", "torch", "vmas"):
                skipped.append(f"{name} ({missing} not installed)")
                continue
            raise
    dev = check.args.device
    s1, _ = train("chainball/ippo.yaml", [f"device={dev}", "seeds=2", "total_steps=64"], check.work / "compat-cb")
    s2, _ = train("overcooked/ippo.yaml", [f"device={dev}", "seeds=1", "algo.n_envs=4", "total_steps=64",
                                           "eval.episodes=2"], check.work / "compat-oc")
    say(f"[compat] medoe's {len(names)} modules import ({len(skipped)} optional left out: "
        f"{', '.join(skipped) or 'none'}); a tabular and an MLP update ran on {s2.machine.get('device_kind')}")
    return {"modules": len(names), "optional_not_installed": skipped, "jax": jax.__version__,
            "tabular_batching": s1.machine.get("batching"), "mlp_batching": s2.machine.get("batching")}


def overcooked_shapes(P: int):
    from medoe.envs import env_config, make_env
    from medoe.studies.flops import ppo_flops_per_update
    from medoe.train.config import load_config
    cfg = load_config(ROOT / "configs/overcooked/ippo.yaml")
    env = make_env(env_config("overcooked"))
    return cfg, env, ppo_flops_per_update(cfg.algo, env)


def matmul(check: Check) -> dict:
    import jax

    from medoe.studies.flops import machine_limits
    _, env, work = overcooked_shapes(1)
    gpu = check.device.platform == "gpu"
    large = 8192 if gpu else 1024
    populations = (1, 16, 48) if gpu and not check.quick else (1, 4)
    out = {"large_size": large, "by_precision": {}}
    with jax.default_device(check.device):
        default = "default (TF32 on this GPU's tensor cores)" if gpu else "default (float32 on a CPU)"
        for precision, label in ((None, default), ("highest", "highest (float32)")):
            rows = {}
            for P in populations:
                lim = machine_limits(work["layer_shapes"], batch=env.n_agents * P, precision=precision,
                                     large_size=large, large=rows[populations[0]]["large_flop_per_s"] if rows else None)
                rows[P] = lim
            out["by_precision"][precision or "default"] = {
                "label": label, "large_tflop_per_s": rows[populations[0]]["large_flop_per_s"] / 1e12,
                "layer_tflop_per_s": {str(P): r["layer_flop_per_s"] / 1e12 for P, r in rows.items()}}
            say(f"[matmul] {label}: {large}^3 {rows[populations[0]]['large_flop_per_s'] / 1e12:.2f} TFLOP/s; at the "
                f"learner's layer shapes " + ", ".join(f"P={P}: {r['layer_flop_per_s'] / 1e12:.2f}"
                                                      for P, r in rows.items()) + " TFLOP/s")
    return out


def overcooked_env(check: Check) -> dict:
    import jax

    from medoe.studies.bench import raw_env_rate
    from medoe.envs import env_config, make_env
    env = make_env(env_config("overcooked"))
    counts = (256, 1024) if check.quick else (4096, 16384, 65536)
    rows = {}
    with jax.default_device(check.device):
        for n in counts:
            rows[str(n)] = raw_env_rate(env, n, n_steps=50 if check.quick else 400, repeats=2, with_obs=True)
            say(f"[overcooked_env] {n:,} envs: {rows[str(n)]:,.0f} raw env-steps/s (random actions, auto-reset, "
                f"observations computed)")
    return {"raw_env_steps_per_s": rows}


def overcooked_ppo(check: Check) -> dict:
    cfg0, env, work = overcooked_shapes(1)
    dev = check.args.device
    populations = check.args.ppo_populations or ((1, 4) if check.quick else (1, 16, 48))
    updates = check.args.ppo_updates or (4 if check.quick else 300)
    spu = cfg0.algo.n_envs * cfg0.algo.n_steps
    rates = check.results["sections"].get("matmul", {}).get("by_precision", {})
    rows = []
    for P in populations:
        summary, trainer = train("overcooked/ippo.yaml", [f"device={dev}", f"seeds={P}", f"total_steps={updates * spu}",
                                                          "checkpoint.snapshots=1"], check.work / f"oc-P{P}")
        loop = summary.timing["loop"]
        rate = rate_of(summary)
        row = {"P": P, "updates": updates, "batching": summary.machine.get("batching"),
               "compile_s": round(trainer.compile_time, 2), "train_s": summary.train_s,
               "env_steps_per_s": rate, "per_update_s": loop["chunks_s"] / max(updates, 1), "loop": loop,
               "useful_tflop_per_s": rate * work["flop_per_env_step"] / 1e12}
        for precision, r in rates.items():
            layer = r.get("layer_tflop_per_s", {}).get(str(P))
            if layer:
                row[f"of_layer_rate_{precision}"] = row["useful_tflop_per_s"] / layer
            row[f"of_large_rate_{precision}"] = row["useful_tflop_per_s"] / r["large_tflop_per_s"]
        rows.append(row)
        fr = "; ".join(f"{row[f'of_layer_rate_{p}']:.1%} of the {p} rate at its shapes"
                       for p in rates if f"of_layer_rate_{p}" in row)
        say(f"[overcooked_ppo] P={P:>2} ({row['batching']}): {rate:,.0f} env-steps/s, {row['per_update_s'] * 1e3:.2f} ms "
            f"per update of the population, {row['useful_tflop_per_s']:.3f} useful TFLOP/s{'; ' + fr if fr else ''}; "
            f"compile {trainer.compile_time:.1f} s; loop: chunks {loop['chunks_s']:.2f} s, evaluation "
            f"{loop['evaluation_s']:.2f} s, checkpoint {loop['checkpoint_s']:.2f} s, host {loop['host_s']:.3f} s")
    projection = host_wait_projection(rows[-1], check)
    say(f"[overcooked_ppo] the paper's fine-tuning stage ({projection['runs']} runs x "
        f"{projection['steps_per_run']:,} steps, evaluations every {projection['eval_period']:,}, checkpoints every "
        f"{projection['checkpoint_period']:,}, {projection['snapshots']} snapshots), projected from P="
        f"{rows[-1]['P']}: device busy {projection['device_s']:.0f} s, host-only {projection['host_only_s']:.1f} s "
        f"-> the device waits on the host {projection['device_waits_fraction']:.2%} of the time")
    return {"flop_per_env_step": work["flop_per_env_step"], "precision": "JAX default (TF32 on Ampere/Hopper)",
            "rows": rows, "paper_finetune_projection": projection}


def host_wait_projection(row: dict, check: Check) -> dict:
    """The share of the paper's Overcooked fine-tuning stage in which the device would wait on the host: the
    measured per-update, per-evaluation, per-checkpoint and between-chunk host times of ``row``'s population,
    scaled to the stage's budget and periods (``configs/overcooked/finetune.yaml``; chunks as the runner cuts
    them: at every evaluation, checkpoint, snapshot and ``log.max_chunk_updates``)."""
    from medoe.train.config import load_config
    cfg = load_config(ROOT / "configs/overcooked/finetune.yaml")
    spu = cfg.algo.n_envs * cfg.algo.n_steps
    updates = math.ceil(cfg.total_steps / spu)
    every = lambda steps: max(1, math.ceil(steps / spu)) if steps else updates          # noqa: E731
    snap = max(1, updates // cfg.checkpoint.snapshots) if cfg.checkpoint.snapshots else updates
    chunk = min(cfg.log.max_chunk_updates, every(cfg.eval.period), every(cfg.checkpoint.period), snap)
    chunks, evals, ckpts = math.ceil(updates / chunk), math.ceil(updates / every(cfg.eval.period)), \
        math.ceil(updates / every(cfg.checkpoint.period))
    snaps = cfg.checkpoint.snapshots or 0
    loop = row["loop"]
    per_eval = loop["evaluation_s"] / max(loop["evaluations"], 1)
    per_ckpt = loop["checkpoint_s"] / max(loop["checkpoints"], 1)
    per_snap = loop["snapshot_s"] / loop["snapshots"] if loop.get("snapshots") else per_ckpt   # else: at most
    per_chunk_host = loop["host_s"] / max(loop["chunks"], 1)
    device_s = updates * row["per_update_s"] + evals * per_eval
    host_only = chunks * per_chunk_host + ckpts * per_ckpt + snaps * per_snap
    return {"runs": 48, "measured_at_P": row["P"], "written": "in the background (io.BackgroundWrites): the "
            "device waits only for the copy to host memory", "steps_per_run": cfg.total_steps, "updates": updates,
            "chunks": chunks, "eval_period": cfg.eval.period, "checkpoint_period": cfg.checkpoint.period,
            "snapshots": snaps, "device_s": device_s, "host_only_s": host_only,
            "device_waits_fraction": host_only / (device_s + host_only) if device_s + host_only else None,
            "per_update_s": row["per_update_s"], "per_evaluation_s": per_eval, "per_checkpoint_s": per_ckpt,
            "per_snapshot_s": per_snap,
            "host_per_chunk_s": per_chunk_host}


def football(check: Check) -> dict:
    """VMAS football on the jax backend (the default: the fork's physics and AI in JAX, no torch or vmas): the
    compiled env's raw env-steps/s on the device, then the paper's learner training the attack drill."""
    from medoe.studies.bench_football import jax_rate
    dev = check.args.device
    n = 256 if check.quick else 4096
    raw = jax_rate("football", n, steps=20 if check.quick else 200)
    say(f"[football] jax backend on {check.device}, 4v4 target, {n:,} envs: {raw:,.0f} raw env-steps/s")
    seeds, per_run = (1, 64) if check.quick else (4, 1024)
    summary, _ = train("football/attack.yaml", [f"device={dev}", f"seeds={seeds}", f"algo.n_envs={per_run}",
                                                f"total_steps={2 * per_run * 64}", "eval.episodes=8"],
                       check.work / "football")
    t = summary.timing
    say(f"[football] PPO on the attack drill (paper settings, {seeds} runs x {per_run} envs = {seeds * per_run:,} "
        f"envs): {rate_of(summary):,.0f} training env-steps/s, compile {t.get('compile_s', 0):.1f} s")
    return {"backend": "jax", "envs": n, "raw_env_steps_per_s": raw, "training_envs": seeds * per_run,
            "training_env_steps_per_s": rate_of(summary), "compile_s": t.get("compile_s")}


def chainball(check: Check) -> dict:
    runs, steps = (32, 20_000) if check.quick else (256, 200_000)
    summary, trainer = train("chainball/ippo.yaml", [f"device={check.args.device}", f"seeds={runs}",
                                                     f"total_steps={steps}"], check.work / "chainball")
    say(f"[chainball] tabular IPPO, {runs} runs x {steps:,} steps ({summary.machine.get('batching')}): "
        f"{rate_of(summary):,.0f} env-steps/s, compile {trainer.compile_time:.1f} s")
    return {"runs": runs, "steps_per_run": steps, "env_steps_per_s": rate_of(summary),
            "batching": summary.machine.get("batching"), "compile_s": trainer.compile_time}


def agreement(check: Check) -> dict:
    import jax
    import numpy as np
    dev = check.args.device
    out = {}
    for label, config, overrides in (
            ("chainball", "chainball/ippo.yaml", ["seeds=2" if check.quick else "seeds=4",
                                                  f"total_steps={4000 if check.quick else 20000}"]),
            ("overcooked", "overcooked/ippo.yaml", ["seeds=1" if check.quick else "seeds=2", "algo.n_envs=8",
                                                    "total_steps=512", "eval.episodes=4"])):
        finals = {}
        for d in ("cpu", dev):
            summary, trainer = train(config, [f"device={d}", *overrides], check.work / f"agree-{label}-{d}")
            leaves = jax.tree_util.tree_leaves(jax.device_get(trainer.final_states.params["actor"]))
            finals[d] = ([np.asarray(x, np.float64) for x in leaves], summary.machine.get("batching"),
                         summary.values("eval/normalised_return"))
        diff = max(float(np.abs(a - b).max()) for a, b in zip(finals["cpu"][0], finals[dev][0]))
        scale = max(float(np.abs(a).max()) for a in finals["cpu"][0])
        out[label] = {"max_abs_actor_difference": diff, "max_abs_actor_value": scale,
                      "batching": {"cpu": finals["cpu"][1], dev: finals[dev][1]},
                      "final_normalised_return": {"cpu": finals["cpu"][2], dev: finals[dev][2]}}
        say(f"[agreement] {label}, CPU ({finals['cpu'][1]}) vs {dev} ({finals[dev][1]}): max |actor parameter "
            f"difference| {diff:.2e} (largest |value| {scale:.2f}); final normalised returns CPU "
            f"{np.round(finals['cpu'][2], 3).tolist()}, {dev} {np.round(finals[dev][2], 3).tolist()}")
    return out


def study_steps(total_s: float) -> int:
    """Calls of ``benchmarks/gpu_study.sh`` (each at most ``STUDY_STEP_S`` of work) a projection of ``total_s``
    needs; a step that does not fit whole is not started, so this is a lower bound."""
    return max(1, math.ceil(total_s / STUDY_STEP_S))


def plans(check: Check) -> dict:
    from medoe.studies.estimate import fmt_duration
    from medoe.studies.reproduce import reproduce
    out = {}
    for env in ("overcooked", "football"):
        os.environ["MEDOE_CALIBRATION_S"] = str(PLAN_CALIBRATION[env][1 if check.quick else 0])
        buf = io.StringIO()

        class Tee(io.TextIOBase):
            def write(self, s):
                sys.__stdout__.write(s)
                buf.write(s)
                return len(s)

            def flush(self):
                sys.__stdout__.flush()
        with contextlib.redirect_stdout(Tee()):
            result = reproduce(env, budget="quick" if check.quick else "paper", plan_only=True,
                               device=check.args.device, out=check.work / f"plan-{env}")
        text = buf.getvalue()
        write_text(check.out / f"plan-{env}.txt", text)
        eta = result["estimates"]
        total = sum(eta.values())
        out[env] = {"estimates_s": eta, "total_s": total, "calibration_s": float(os.environ["MEDOE_CALIBRATION_S"]),
                    "study_steps": study_steps(total),
                    "not_estimated": [line.strip() for line in text.splitlines() if "not estimated" in line
                                      and line.strip().startswith(("source", "fine-tuning", "from scratch"))]}
        say(f"[plans] {env} {'quick' if check.quick else 'paper'} study on {check.device.device_kind}: projected "
            f"{fmt_duration(total)} "
            f"(" + ", ".join(f"{k} {fmt_duration(v)}" for k, v in eta.items()) + f"): {study_steps(total)} "
            f"resumable step(s) of benchmarks/gpu_study.sh {env} at {STUDY_STEP_S} s")
    oc, unknown = out["overcooked"]["total_s"], len(out["overcooked"]["not_estimated"])
    fits = oc <= BORROWED_CALL_S if oc > BORROWED_CALL_S or not unknown else None      # None: cannot tell
    out["overcooked_fits_one_borrowed_call"] = fits
    verdict = {True: "fits", False: "does NOT fit", None: "may or may not fit"}[fits]
    say(f"[plans] the Overcooked study {verdict} one borrowed call of {BORROWED_CALL_S // 60} minutes "
        f"({fmt_duration(oc)} projected for its curricula" + (f", {unknown} population(s) not estimated" if unknown
                                                              else "")
        + "; the DoE classifiers, the forgetting study and the report are not estimated)")
    os.environ.pop("MEDOE_CALIBRATION_S", None)
    return out


#: in this order: the studies' price (plans) before the sections that only add detail
SECTIONS = {"compat": compat, "matmul": matmul, "overcooked_env": overcooked_env, "overcooked_ppo": overcooked_ppo,
            "plans": plans, "football": football, "chainball": chainball, "agreement": agreement}


# ---- the Markdown ----------------------------------------------------------------------------------------------
def markdown(r: dict) -> str:
    env = (r.get("environment") or {}).get("versions", {})
    sec = r["sections"]
    lines = [f"# medoe GPU check ({'quick' if r['quick'] else 'full'}, --device {r['device_arg']})", "",
             f"Started {r['started']}; {r.get('elapsed_s', 0):.0f} s of a {r['budget_s']:.0f} s budget.", "",
             "Versions: " + ", ".join(f"{k} {v}" for k, v in env.items() if k != "executable"), ""]
    if r.get("device"):
        lines += [f"Device: {r['device']}", ""]
    if r.get("stopped"):
        lines += [f"**Stopped before the measurements:** {r['stopped']}", ""]
    for name, s in sec.items():
        if "skipped" in s or "failed" in s:
            lines += [f"- **{name}**: {s.get('skipped') or 'failed: ' + s['failed']}"]
    lines.append("")
    m = sec.get("matmul", {})
    if "by_precision" in m:
        lines += ["## Matrix products (measured here)", "", "| precision | large square | learner's layer shapes |",
                  "|---|---:|---|"]
        for p in m["by_precision"].values():
            lines.append(f"| {p['label']} | {p['large_tflop_per_s']:.2f} TFLOP/s ({m['large_size']}^3) | "
                         + ", ".join(f"P={k}: {v:.2f}" for k, v in p["layer_tflop_per_s"].items()) + " TFLOP/s |")
        lines.append("")
    e = sec.get("overcooked_env", {})
    if "raw_env_steps_per_s" in e:
        lines += ["## Overcooked, raw", "", "| envs | env-steps/s |", "|---:|---:|"]
        lines += [f"| {int(k):,} | {v:,.0f} |" for k, v in e["raw_env_steps_per_s"].items()] + [""]
    o = sec.get("overcooked_ppo", {})
    if "rows" in o:
        lines += ["## Overcooked MLP IPPO at the paper's settings (learner at JAX's default precision)", "",
                  "| P | batching | env-steps/s | ms per update | useful TFLOP/s | of the default rate at its shapes | "
                  "of the float32 rate at its shapes | compile s |", "|---:|---|---:|---:|---:|---:|---:|---:|"]
        for row in o["rows"]:
            lines.append(f"| {row['P']} | {row['batching']} | {row['env_steps_per_s']:,.0f} | "
                         f"{row['per_update_s'] * 1e3:.2f} | {row['useful_tflop_per_s']:.3f} | "
                         f"{row.get('of_layer_rate_default', float('nan')):.1%} | "
                         f"{row.get('of_layer_rate_highest', float('nan')):.1%} | {row['compile_s']:.1f} |")
        pr = o["paper_finetune_projection"]
        lines += ["", f"Paper fine-tuning stage ({pr['runs']} runs x {pr['steps_per_run']:,} steps, {pr['chunks']} "
                      f"compiled chunks), projected from P={pr['measured_at_P']}: device busy {pr['device_s']:.0f} s, "
                      f"host-only work {pr['host_only_s']:.1f} s: **the device waits on the host "
                      f"{pr['device_waits_fraction']:.2%} of the time**.", ""]
    f = sec.get("football", {})
    if "raw_env_steps_per_s" in f:
        lines += ["## VMAS football (jax backend)", "",
                  f"- raw 4v4 target, {f['envs']:,} envs: {f['raw_env_steps_per_s']:,.0f} env-steps/s",
                  f"- PPO on the attack drill, {f['training_envs']:,} envs: {f['training_env_steps_per_s']:,.0f} "
                  f"env-steps/s (compile {f['compile_s'] or 0:.1f} s)", ""]
    c = sec.get("chainball", {})
    if "env_steps_per_s" in c:
        lines += [f"## Chainball\n\n{c['runs']} runs x {c['steps_per_run']:,} steps ({c['batching']}): "
                  f"{c['env_steps_per_s']:,.0f} env-steps/s\n"]
    a = sec.get("agreement", {})
    if a and "failed" not in a and "skipped" not in a:
        lines += ["## CPU against the device", ""]
        for label, v in a.items():
            if isinstance(v, dict) and "max_abs_actor_difference" in v:
                returns = "; ".join(f"{d}: {[round(x, 3) for x in xs if x is not None]}"
                                    for d, xs in v["final_normalised_return"].items())
                lines.append(f"- {label}: max |actor parameter difference| {v['max_abs_actor_difference']:.2e} "
                             f"(largest |value| {v['max_abs_actor_value']:.2f}); final normalised returns "
                             f"{returns}")
        lines.append("")
    p = sec.get("plans", {})
    if "overcooked" in p:
        lines += ["## The paper's studies on this device (`medoe reproduce ENV --plan --device ...`)", ""]
        for env in ("overcooked", "football"):
            if env in p:
                lines.append(f"- {env}: {p[env]['total_s'] / 60:.1f} min projected ("
                             + ", ".join(f"{k} {v / 60:.1f} min" for k, v in p[env]["estimates_s"].items())
                             + f"); calibration budget {p[env]['calibration_s']:g} s; plan-{env}.txt has every stage;"
                             f" {p[env]['study_steps']} step(s) of `benchmarks/gpu_study.sh {env}` at "
                             f"{STUDY_STEP_S} s each")
        verdict = {True: "fits", False: "does not fit", None: "may or may not fit (populations not estimated)"}[
            p["overcooked_fits_one_borrowed_call"]]
        lines += [f"- the Overcooked study {verdict} one borrowed call of {BORROWED_CALL_S // 60} minutes", ""]
    return "\n".join(lines) + "\n"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", choices=["gpu", "cpu"], default="gpu")
    parser.add_argument("--quick", action="store_true", help="small sizes: check that every section runs")
    parser.add_argument("--out", required=True, help="results folder")
    parser.add_argument("--budget-s", type=float, default=None, help="seconds for all sections (default 460; "
                        "quick 170); a section that would not fit in what is left is skipped")
    parser.add_argument("--sections", type=lambda s: [x for x in s.split(",") if x], default=None,
                        help=f"comma-separated subset of {','.join(SECTIONS)}")
    parser.add_argument("--ppo-populations", type=lambda s: tuple(int(x) for x in s.split(",")), default=None,
                        help="overcooked_ppo's population sizes (default 1,16,48; quick 1,4)")
    parser.add_argument("--ppo-updates", type=int, default=None, help="overcooked_ppo's updates per population "
                        "(default 300; quick 4)")
    args = parser.parse_args()
    if args.sections and set(args.sections) - set(SECTIONS):
        parser.error(f"--sections: unknown {sorted(set(args.sections) - set(SECTIONS))}; allowed: {', '.join(SECTIONS)}")
    import jax

    from medoe.core.runtime import setup_jax
    setup_jax()
    try:
        device = jax.devices(args.device)[0]
    except RuntimeError as err:
        say(f"gpu check: JAX {jax.__version__} finds no {args.device} device ({err}); on a machine with a "
            f"registry: pip install -e '.[cuda]'")
        return 1
    check = Check(args, device)
    check.results["device"] = f"{device} ({device.device_kind}); JAX {jax.__version__}, devices {jax.devices()}"
    say(f"gpu check: JAX {jax.__version__} on {device} ({device.device_kind}); budget {check.budget:.0f} s")
    result = check.run("compat", lambda: compat(check))
    if result is not None and "failed" in result:
        check.results["stopped"] = (f"medoe does not run with JAX {jax.__version__} here: {result['failed']} "
                                    f"(the first incompatibility; no measurement was made)")
        check.write()
        say(f"gpu check: STOPPED: {check.results['stopped']}")
        return 2
    for name, fn in SECTIONS.items():
        if name != "compat":
            check.run(name, lambda fn=fn: fn(check))
    say(f"gpu check: done in {time.perf_counter() - check.t0:.0f} s; results in {check.out}/ "
        f"({', '.join(sorted(p.name for p in check.out.iterdir()))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
