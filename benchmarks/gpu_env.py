"""The GPU check's first step: make this interpreter able to run medoe from the checkout, offline.

Run by ``benchmarks/gpu_check.sh`` before anything imports JAX. Standard library only (``packaging`` when the
interpreter has it, for version ranges). It

1. reads medoe's requirements from ``pyproject.toml``: the core dependencies, which are all the default jax
   backend of every environment needs (VMAS football included); ``--extras vmas`` adds the vmas backend's
   torch and vmas;
2. takes every one the interpreter already satisfies as it is: its JAX, its torch (see ``TORCH_OFF_PIN``);
3. installs, from the wheel folder alone (``benchmarks/prepare_gpu_wheels.sh`` makes it), only the
   distributions this interpreter lacks, into a folder of their own (``--site``, put first on PYTHONPATH by
   the shell script) -- ``pip install --no-index --no-deps --target``, with pip's configuration files ignored
   and every proxy pointed at a closed port, so no registry can be reached even by mistake;
4. stops with a message that names what is missing when a requirement is neither installed nor in the folder,
   or is installed at a version outside medoe's range;
5. prints every version it found and writes them to ``OUT/environment.json``.

medoe itself is never installed: the shell script puts the checkout's ``src`` on PYTHONPATH.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: torch is pinned (``torch==2.13.0``) in the football extra so that pip on a CPU machine takes the CPU build;
#: the pin is not a compatibility limit. Where a torch is already installed (the GPU machine's CUDA build),
#: the check takes it if it is at least this version (vmas 1.5.2 needs torch >= 2.1; tested here: 2.13.0).
TORCH_OFF_PIN = "2.1"

#: what the check prints the versions of, beyond medoe's requirements
ALSO_SHOWN = ("jaxlib", "jax-cuda13-plugin", "jax-cuda13-pjrt", "jax-cuda12-plugin", "jax-cuda12-pjrt", "flax",
              "chex", "gym", "pyglet", "pip")

#: environment of every pip call: no configuration file (no index or find-links from it), no index, and a
#: proxy on a closed port, so that a network access fails at once instead of reaching a registry
OFFLINE = {"PIP_CONFIG_FILE": os.devnull, "PIP_NO_INDEX": "1", "PIP_FIND_LINKS": "", "PIP_EXTRA_INDEX_URL": "",
           "PIP_INDEX_URL": "http://127.0.0.1:9/closed", "http_proxy": "http://127.0.0.1:9",
           "https_proxy": "http://127.0.0.1:9", "HTTP_PROXY": "http://127.0.0.1:9",
           "HTTPS_PROXY": "http://127.0.0.1:9", "no_proxy": "", "NO_PROXY": "", "PIP_DISABLE_PIP_VERSION_CHECK": "1"}


def norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def requirements(extras=()) -> list[str]:
    import tomllib
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    return reqs


def split(req: str) -> tuple[str, str]:
    """(name, version specifier) of a requirement line without markers or extras, e.g. 'jax>=0.10.2,<0.13'."""
    m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[[^\]]*\])?\s*(.*)", req.split(";")[0])
    return m.group(1), m.group(3).strip()


def satisfies(version: str, spec: str) -> bool | None:
    """Whether ``version`` is in ``spec`` (None: ``packaging`` not importable, so not checked)."""
    if not spec:
        return True
    try:
        from packaging.specifiers import SpecifierSet
        from packaging.version import Version
    except ImportError:
        return None
    return Version(version) in SpecifierSet(spec, prereleases=True)


def applies(req: str) -> bool:
    """Whether a requirement's environment marker (``; python_version < "3.11"``) holds here (True when it has
    none, or when ``packaging`` cannot tell)."""
    if ";" not in req:
        return True
    try:
        from packaging.markers import Marker
    except ImportError:
        return True
    return Marker(req.split(";", 1)[1]).evaluate({"extra": ""})


def installed(name: str, paths: list[str] | None = None) -> str | None:
    try:
        if paths is None:
            return metadata.version(name)
        found = [d for d in metadata.distributions(path=paths) if norm(d.metadata["Name"]) == norm(name)]
        return found[0].version if found else None
    except metadata.PackageNotFoundError:
        return None


def wheels(folder: Path) -> dict[str, Path]:
    """The wheel folder's distributions, by normalised name (one version of each; two stop the check)."""
    out: dict[str, Path] = {}
    for path in sorted(folder.glob("*.whl")) if folder.is_dir() else []:
        name = norm(path.name.split("-")[0])
        if name in out:
            raise SystemExit(f"gpu check: the wheel folder {folder} holds two versions of {name} ({out[name].name}, "
                             f"{path.name}); keep one")
        out[name] = path
    return out


def wheel_requires(path: Path) -> list[str]:
    """A wheel's own requirements (without extras-only ones)."""
    with zipfile.ZipFile(path) as z:
        meta = next(n for n in z.namelist() if n.endswith(".dist-info/METADATA"))
        lines = z.read(meta).decode().splitlines()
    return [line.split(":", 1)[1].strip() for line in lines
            if line.startswith("Requires-Dist:") and "extra ==" not in line]


def plan(reqs: list[str], folder: Path) -> tuple[list[Path], list[str], dict]:
    """(wheels to install, problems, what was found): a requirement already installed is kept (torch at
    ``TORCH_OFF_PIN`` or newer whatever the pin); a missing one comes from the folder with its own missing
    requirements, transitively."""
    available = wheels(folder)
    chosen: dict[str, Path] = {}
    problems: list[str] = []
    found: dict[str, dict] = {}
    todo = [(r, "medoe") for r in reqs]
    while todo:
        req, wanted_by = todo.pop(0)
        if not applies(req):
            continue
        name, spec = split(req)
        key = norm(name)
        if key in found or key in chosen:
            continue
        have = installed(name)
        if have is not None:
            ok = satisfies(have, f">={TORCH_OFF_PIN}" if key == "torch" else spec)
            found[key] = {"name": name, "version": have, "wanted": spec, "from": "this interpreter",
                          "wanted_by": wanted_by}
            if ok is False:
                allowed = f">={TORCH_OFF_PIN} (the check's rule for an installed torch)" if key == "torch" else spec
                problems.append(f"{name} {have} is installed; medoe needs {name}{allowed}")
            continue
        if key in available:
            chosen[key] = available[key]
            version = available[key].name.split("-")[1]
            found[key] = {"name": name, "version": version, "wanted": spec, "from": f"wheel {available[key].name}",
                          "wanted_by": wanted_by}
            if satisfies(version, spec) is False:
                problems.append(f"the wheel folder's {available[key].name} is not {name}{spec}")
            todo += [(r, name) for r in wheel_requires(available[key])]
            continue
        problems.append(f"{name}{spec} (needed by {wanted_by}) is not installed and not in the wheel folder "
                        f"{folder}: prepare it with bash benchmarks/prepare_gpu_wheels.sh {folder}")
    return list(chosen.values()), problems, found


def install(paths: list[Path], site: Path) -> None:
    """``pip install --no-index --no-deps --target site`` of the given wheel files, offline."""
    if not paths:
        print("gpu check: nothing to install (this interpreter has every requirement)")
        return
    site.mkdir(parents=True, exist_ok=True)
    print(f"gpu check: installing {len(paths)} wheel(s) offline into {site}: "
          + ", ".join(p.name for p in paths), flush=True)
    cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-index", "--no-deps", "--no-compile",
           "--no-cache-dir", "--upgrade", "--target", str(site), *map(str, paths)]
    done = subprocess.run(cmd, env={**os.environ, **OFFLINE})
    if done.returncode:
        raise SystemExit(f"gpu check: pip could not install the wheels offline (exit {done.returncode}); "
                         f"command: {' '.join(cmd)}")


def versions(site: Path) -> dict:
    """Every version the check runs with: the requirements and ``ALSO_SHOWN``, from the site folder first."""
    import platform
    paths = [str(site), *sys.path] if site.is_dir() else None
    names = sorted({split(r)[0] for r in requirements()} | set(ALSO_SHOWN), key=str.lower)
    out = {"python": platform.python_version(), "executable": sys.executable, "machine": platform.machine()}
    for name in names:
        v = installed(name, paths)
        if v is not None:
            out[name] = v
    try:
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        out["medoe"] = f"checkout {commit or 'unknown'}{' (with local changes)' if dirty else ''}"
    except (OSError, subprocess.SubprocessError):
        out["medoe"] = "checkout (no git)"
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--wheels", type=Path, required=True, help="the carried wheel folder")
    parser.add_argument("--site", type=Path, required=True, help="where missing wheels are installed")
    parser.add_argument("--out", type=Path, required=True, help="results folder (environment.json)")
    parser.add_argument("--extras", type=lambda v: tuple(x for x in v.split(",") if x), default=(),
                        help="medoe extras to require as well, comma-separated (vmas: the vmas backend's torch and vmas)")
    parser.add_argument("--label", default="gpu check", help="the caller's name in messages (gpu check, gpu study)")
    args = parser.parse_args()
    work = "measurement" if args.label == "gpu check" else "work"
    if sys.version_info < (3, 11):
        raise SystemExit(f"gpu check: Python {sys.version.split()[0]} is too old (needs 3.11+ for tomllib)")
    to_install, problems, found = plan(requirements(args.extras), args.wheels)
    if problems:
        print(f"{args.label}: stopped before any {work}; this interpreter cannot run medoe:", file=sys.stderr)
        for p in problems:
            print(f"  - {p}", file=sys.stderr)
        return 3
    install(to_install, args.site)
    found_versions = versions(args.site)
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"versions": found_versions, "requirements": found,
              "installed_from_wheels": [p.name for p in to_install], "site": str(args.site),
              "offline": "pip ran with --no-index, no configuration file and every proxy on a closed port"}
    tmp = args.out / ".environment.json.tmp"
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(args.out / "environment.json")
    print(f"{args.label}: versions: " + ", ".join(f"{k} {v}" for k, v in found_versions.items()
                                              if k not in ("executable",)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
