"""The agent zoo on disk: save, load, list, verify, remove. It knows nothing of training.

::

    zoo/<task>/<team>/team.json                 manifest: schema, task config and hash, algorithm and
                                                effective hyperparameters, seed, steps, evaluation,
                                                package version, per-agent space signatures, checksums
    zoo/<task>/<team>/<agent>.safetensors       actor/... and critic/... weights
    zoo/<task>/<team>/<agent>.experience.npz    ``obs`` [E, obs_dim]: observations seen in training
    zoo/<task>/combined/<team>/...              target teams formed from zoo teams, with their DoE
                                                classifiers (written by ``medoe.doe``)

A team entry is written into a temporary folder beside its final place and renamed into place, so a
kill never leaves half an entry; paths inside are relative, so a zoo can be copied anywhere.
``verify`` checks every file against the size and SHA-256 recorded in the manifest, and every load
verifies first: a missing, truncated or altered file is reported, not loaded.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .core.io import atomic_write, flatten_named

SCHEMA_VERSION = 1
MANIFEST = "team.json"


class ZooError(RuntimeError):
    """A zoo entry is missing, corrupted, or does not fit where it is used."""


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class NetShape:
    """One network of an agent: ``kind`` (tabular or mlp) and its hidden widths (empty unless mlp)."""
    kind: str
    hidden: tuple[int, ...] = ()

    def text(self) -> str:
        return f"{self.kind}{list(self.hidden) if self.kind == 'mlp' else ''}"


@dataclass(frozen=True)
class Signature:
    """What an agent slot needs of an agent: observation and action spaces and network shapes. In a
    manifest as ``{"obs": {"shape", "one_hot"[, "padded_to"]}, "actions": {"n"}, "actor", "critic"}``."""
    obs_shape: tuple[int, ...]
    one_hot: bool
    n_actions: int
    actor: NetShape
    critic: NetShape
    padded_to: int | None = None          # the observation zero-padded to this width (a smaller source task)

    def fits(self, need: "Signature") -> bool:
        """Whether an agent of this signature can fill a role that needs ``need`` (padding aside)."""
        core = lambda s: (s.obs_shape, s.n_actions, s.actor, s.critic)  # noqa: E731
        return core(self) == core(need)

    def text(self) -> str:
        return ", ".join([f"obs {self.obs_shape}{' one-hot' if self.one_hot else ''}", f"{self.n_actions} actions",
                          f"actor {self.actor.text()}", f"critic {self.critic.text()}"])

    def to_json(self) -> dict:
        obs = {"shape": list(self.obs_shape), "one_hot": self.one_hot}
        if self.padded_to is not None:
            obs["padded_to"] = self.padded_to
        net = lambda n: {"kind": n.kind, "hidden": list(n.hidden)}  # noqa: E731
        return {"obs": obs, "actions": {"n": self.n_actions}, "actor": net(self.actor), "critic": net(self.critic)}

    @classmethod
    def from_json(cls, data: dict) -> "Signature":
        obs, net = data["obs"], lambda n: NetShape(n["kind"], tuple(n.get("hidden", ())))  # noqa: E731
        return cls(tuple(obs["shape"]), bool(obs.get("one_hot")), data["actions"]["n"], net(data["actor"]),
                   net(data["critic"]), obs.get("padded_to"))


def signature(env, actor_cfg, critic_cfg, obs_pad_to: int | None = None) -> Signature:
    """The signature of an agent of ``env`` with these actor and critic configs."""
    net = lambda cfg: NetShape(cfg.kind, tuple(cfg.hidden) if cfg.kind == "mlp" else ())  # noqa: E731
    return Signature((env.obs_dim,), bool(env.one_hot_obs), env.n_actions, net(actor_cfg), net(critic_cfg),
                     obs_pad_to)


def check_fits(agent: str, team: str, have: Signature, need: Signature, role: str) -> None:
    """Fail, naming both signatures, when a zoo agent cannot fill a target role."""
    if not have.fits(need):
        raise ZooError(f"zoo agent {team}/{agent} cannot fill role {role!r}: the agent has "
                       f"[{have.text()}], the role needs [{need.text()}]. If the source task's "
                       f"observation is smaller, declare zero-padding in its task config (obs_pad_to)")


@dataclass
class ZooAgent:
    """One agent of a zoo team: its parameter trees (None when loaded without a template), its experience
    buffer ``[E, obs_dim]`` (None when it kept none), its signature, and (when loaded) its weights as stored,
    flat (``"actor/w"`` -> array)."""
    actor: Any
    critic: Any
    signature: Signature
    experience: np.ndarray | None = None
    flat: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class ZooTeam:
    """A verified team: its manifest (``team.json`` as read), its agents by name, and its folder."""
    manifest: dict
    agents: dict[str, ZooAgent]
    path: Path


@dataclass
class ZooListing:
    """One entry of a zoo listing: its ref (``task/name``), folder, and manifest ({} when unreadable)."""
    ref: str
    path: Path
    manifest: dict


# ---- writing --------------------------------------------------------------------------------------------------
def _weights_bytes(actor: Any, critic: Any) -> bytes:
    from safetensors.numpy import save
    tensors = {f"actor/{k}": np.ascontiguousarray(v) for k, v in flatten_named(actor).items()}
    tensors.update({f"critic/{k}": np.ascontiguousarray(v) for k, v in flatten_named(critic).items()})
    return save(tensors)


def _npz_bytes(**arrays) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def save_entry(root: str | Path, task: str, name: str, blobs: dict[str, bytes], manifest: dict,
               overwrite: bool = False) -> Path:
    """Write an entry folder ``root/task/name`` holding ``blobs`` (file name -> bytes) and a manifest that
    records their sizes and checksums: built in a temporary folder, then renamed into place."""
    final = Path(root) / task / name
    if final.exists() and not overwrite:
        raise ZooError(f"{final} exists already")
    writer = f"{socket.gethostname()}-{os.getpid()}"      # unique on a file system that nodes share
    tmp = final.parent / f".{final.name}.tmp-{writer}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    try:
        files = {}
        for fname, data in blobs.items():
            atomic_write(tmp / fname, data)
            files[fname] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
        body = {"schema": SCHEMA_VERSION, "name": name, "task_id": task, **manifest, "files": files,
                "package_version": __version__, "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write(tmp / MANIFEST, (json.dumps(body, indent=2) + "\n").encode())
        if final.exists():
            old = final.parent / f".{final.name}.old-{writer}"
            os.replace(final, old)
            os.replace(tmp, final)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return final


def save_team(root: str | Path, task: str, name: str, agents: dict[str, ZooAgent], manifest: dict,
              overwrite: bool = False) -> Path:
    """Write one team entry: ``agents`` by name (their ``flat`` is not used), ``manifest`` everything else the
    entry records (task, algorithm, seed, ...)."""
    blobs, members = {}, {}
    for agent, member in agents.items():
        weights = f"{agent}.safetensors"
        files = {"weights": weights}
        blobs[weights] = _weights_bytes(member.actor, member.critic)
        if member.experience is not None:
            files["experience"] = experience = f"{agent}.experience.npz"
            blobs[experience] = _npz_bytes(obs=np.asarray(member.experience, np.float32))
        members[agent] = {"signature": member.signature.to_json(), "files": files}
    return save_entry(root, task, name, blobs, {"kind": "team", **manifest, "agents": members}, overwrite)


# ---- reading --------------------------------------------------------------------------------------------------
def team_dir(root: str | Path, ref: str) -> Path:
    """A team by ``task/name`` or by bare name (searched over tasks)."""
    root = Path(root)
    direct = root / ref
    if (direct / MANIFEST).exists() or direct.is_dir() and "/" in ref:
        return direct
    hits = [p.parent for p in root.glob(f"*/{ref}/{MANIFEST}")] + [p.parent for p in root.glob(f"*/*/{ref}/{MANIFEST}")]
    if not hits:
        known = ", ".join(sorted(e.ref for e in list_teams(root))) or "none"
        raise ZooError(f"zoo {root}: no team {ref!r}; teams: {known}")
    if len(hits) > 1:
        raise ZooError(f"zoo {root}: {ref!r} is ambiguous ({', '.join(str(h.relative_to(root)) for h in hits)}); "
                       f"give it as task/name")
    return hits[0]


def read_manifest(path: Path) -> dict:
    file = path / MANIFEST
    if not file.exists():
        raise ZooError(f"{path}: no {MANIFEST}")
    try:
        body = json.loads(file.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ZooError(f"{file}: not valid JSON ({err})") from None
    if body.get("schema") != SCHEMA_VERSION:
        raise ZooError(f"{file}: schema {body.get('schema')!r}; this medoe reads schema {SCHEMA_VERSION}")
    return body


def verify(path: str | Path) -> list[str]:
    """Problems with one team entry (empty when every file is present and matches its checksum)."""
    path = Path(path)
    try:
        body = read_manifest(path)
    except ZooError as err:
        return [str(err)]
    problems = []
    for name, meta in body.get("files", {}).items():
        f = path / name
        if not f.exists():
            problems.append(f"{f}: missing")
        elif f.stat().st_size != meta["bytes"]:
            problems.append(f"{f}: {f.stat().st_size} bytes, the manifest says {meta['bytes']} (truncated?)")
        elif sha256(f) != meta["sha256"]:
            problems.append(f"{f}: checksum differs from the manifest (altered)")
    return problems


def unfinished_entries(root: str | Path) -> list[Path]:
    """Entry folders that hold files but no manifest (which is written last): a write that never finished."""
    root = Path(root)
    out = []
    for path in sorted(root.glob("*/*/")) + sorted(root.glob("*/combined/*/")):
        if path.name == "combined" or path.name.startswith(".") or (path / MANIFEST).exists():
            continue
        if any(f.is_file() for f in path.iterdir()):
            out.append(path)
    return out


def list_teams(root: str | Path) -> list[ZooListing]:
    root = Path(root)
    out = []
    for file in sorted(root.glob(f"*/*/{MANIFEST}")) + sorted(root.glob(f"*/combined/*/{MANIFEST}")):
        try:
            body = json.loads(file.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError):
            body = {}
        out.append(ZooListing(str(file.parent.relative_to(root)), file.parent, body))
    return out


def load_team(root: str | Path, ref: str, templates: dict[str, tuple[Any, Any]] | None = None) -> ZooTeam:
    """A verified team. ``templates`` (agent -> (actor tree, critic tree)) gives the structure to load weights
    into; an agent without one comes back with its weights flat only."""
    path = team_dir(root, ref)
    problems = verify(path)
    if problems:
        raise ZooError(f"zoo team {ref} is damaged and was not loaded:\n  " + "\n  ".join(problems))
    body = read_manifest(path)
    from safetensors.numpy import load
    agents = {}
    for agent, member in body["agents"].items():
        files = member["files"]
        tensors = load((path / files["weights"]).read_bytes())
        actor = critic = experience = None
        if templates is not None and agent in templates:
            actor = _fill(tensors, "actor", templates[agent][0], f"{ref}/{agent}")
            critic = _fill(tensors, "critic", templates[agent][1], f"{ref}/{agent}")
        if "experience" in files:
            with np.load(path / files["experience"], allow_pickle=False) as data:
                experience = data["obs"]
        agents[agent] = ZooAgent(actor, critic, Signature.from_json(member["signature"]), experience, tensors)
    return ZooTeam(body, agents, path)


def _fill(tensors: dict, prefix: str, template: Any, where: str):
    import jax
    leaves, treedef = jax.tree_util.tree_flatten_with_path(template)
    named = flatten_named(template)
    out = []
    for (p, leaf), key in zip(leaves, named):
        full = f"{prefix}/{key}"
        if full not in tensors:
            raise ZooError(f"zoo agent {where}: no tensor {full!r} (its networks differ from the role's)")
        arr = tensors[full]
        if arr.shape != np.shape(leaf):
            raise ZooError(f"zoo agent {where}: {full} has shape {arr.shape}, the role needs {np.shape(leaf)}")
        out.append(arr)
    return jax.tree_util.tree_unflatten(treedef, out)


def remove(root: str | Path, ref: str) -> Path:
    path = team_dir(root, ref)
    trash = path.parent / f".{path.name}.removing-{os.getpid()}"
    os.replace(path, trash)          # one rename: the entry is gone at once, even if the delete is cut short
    shutil.rmtree(trash)
    return path


def describe(root: str | Path, ref: str) -> str:
    path = team_dir(root, ref)
    body = read_manifest(path)
    lines = [f"{body['task_id']}/{body['name']}  ({path})"]
    for key in ("kind", "algorithm", "seed", "steps", "config_hash"):
        if key in body:
            lines.append(f"  {key}: {body[key]}")
    if "evaluation" in body:
        ev = body["evaluation"]
        lines.append("  evaluation: " + ", ".join(f"{k.split('/', 1)[-1]} {v:.3f}" for k, v in ev.items()
                                                  if isinstance(v, float)))
    if "hyperparameters" in body:
        lines.append("  hyperparameters: " + ", ".join(f"{k}={v}" for k, v in body["hyperparameters"].items()
                                                       if not isinstance(v, dict)))
    for agent, member in body.get("agents", {}).items():
        lines.append(f"  {agent}: {Signature.from_json(member['signature']).text()}; files {', '.join(member['files'].values())}")
    if body.get("sources"):
        lines.append("  sources: " + ", ".join(body["sources"]))
    lines.append(f"  package {body.get('package_version')}, created {body.get('created')}")
    problems = verify(path)
    lines.append("  verify: " + ("ok" if not problems else "; ".join(problems)))
    return "\n".join(lines)


def listing(root: str | Path) -> list[str]:
    """``medoe zoo ls``: a line per entry (its reference, kind, seed, steps and final evaluation, the team return
    beside a normalised one), or one saying the zoo is empty."""
    root = Path(root)
    teams = list_teams(root)
    if not teams:
        return [f"no zoo teams in {root}/ (a curriculum run fills it; another folder: --zoo DIR)"]
    lines = []
    for t in teams:
        m = t.manifest
        ev = m.get("evaluation", {})
        score, team = ev.get("eval/normalised_return", ev.get("eval/team_return")), ev.get("eval/team_return")
        shown = "" if score is None else f"eval {score:.3f}"
        if "eval/normalised_return" in ev and team is not None:      # the team return beside it
            shown += f" (team return {team:.3f})"
        lines.append(f"{t.ref:60s} {m.get('kind', '?'):6s} seed {m.get('seed', '-')!s:4s} "
                     f"steps {m.get('steps', 0):>11,}  " + shown)
    return lines


def verify_zoo(root: str | Path, ref: str | None = None, say=print) -> bool:
    """``medoe zoo verify``: check one entry (``ref``) or every entry, and report entries never finished;
    ``say`` gets a line per entry as it is checked, then the count. True: nothing damaged or unfinished."""
    root = Path(root)
    paths = [team_dir(root, ref)] if ref else [t.path for t in list_teams(root)]
    bad = 0
    for path in paths:
        problems = verify(path)
        bad += bool(problems)
        say(f"{path.relative_to(root)}: " + ("ok" if not problems else "DAMAGED\n  " + "\n  ".join(problems)))
    unfinished = [] if ref else unfinished_entries(root)
    for path in unfinished:
        say(f"{path.relative_to(root)}: INCOMPLETE (files but no {MANIFEST}, which is written last: "
            f"the entry was never finished; remove it or rerun the stage that writes it)")
    say(f"{len(paths)} entries, {bad} damaged" + (f", {len(unfinished)} incomplete" if unfinished else ""))
    return not (bad or unfinished)


def doe_table(root: str | Path, ref: str) -> list[str]:
    """``medoe doe show``: a DoE classifier entry's D(o), per one-hot state (tabular tasks) and agent, after its
    members and validation accuracy; a damaged entry is refused, not loaded."""
    from .algos import doe as doe_lib
    from .core.config import ConfigError
    path = team_dir(root, ref)
    problems = verify(path)
    if problems:
        raise ZooError("damaged entry, not loaded:\n  " + "\n  ".join(problems))
    body = read_manifest(path)
    if body.get("kind") != "doe":
        raise ConfigError(f"doe show {ref}: not a DoE classifier entry; see 'medoe zoo ls' (…/combined/…)")
    params = doe_lib.from_bytes((path / "doe.safetensors").read_bytes())
    obs_dim = params["layers"][0]["w"].shape[1]
    d = doe_lib.predict(params, body["classifier"]["hidden"], np.eye(obs_dim, dtype=np.float32))
    agents = body.get("agents") or [f"agent{i}" for i in range(d.shape[0])]
    return [f"D(o) of {body['name']} (members: {', '.join(body['members'])})",
            f"validation accuracy {', '.join(f'{a:.3f}' for a in body['report']['validation_accuracy'])}",
            "state " + " ".join(f"{a:>7s}" for a in agents),
            *(f"{s:5d} " + " ".join(f"{d[i, s]:7.3f}" for i in range(d.shape[0])) for s in range(obs_dim))]
