"""A stand-in, on this machine, for the borrowed GPU machine's interpreter: a virtual environment that sees this
interpreter's packages except those the GPU machine lacks (``benchmarks/gpu_wheels.txt``) and medoe itself.

The GPU check run through it must install those from the wheel folder, offline, exactly as it would there:
``tests/test_gpu_check.py`` does so, and so can you::

    python benchmarks/simulate_gpu_machine.py /tmp/gpu-machine        # prints /tmp/gpu-machine/bin/python
    PYTHON=/tmp/gpu-machine/bin/python bash benchmarks/gpu_check.sh --device cpu --quick --out /tmp/gpu-check

The packages are not copied: a folder of links to this interpreter's site-packages entries (all but the
excluded distributions' files) is put on the new environment's path by a ``.pth`` file. Editable-install hooks
(``.pth`` files of the source) are not carried over, so medoe is importable only from the checkout.
"""

from __future__ import annotations

import site
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from gpu_env import norm  # noqa: E402  (distribution names as pip compares them)


#: what the GPU machine lacks (benchmarks/gpu_machine_packages.txt) and the check does not carry either: the
#: vmas backend's simulator and the packages only it needs (football runs on the jax backend there)
NOT_ON_MACHINE = {"vmas", "gym", "gym-notices", "pyglet"}


def excluded() -> set[str]:
    names = {"medoe", *NOT_ON_MACHINE}
    for line in (ROOT / "benchmarks" / "gpu_wheels.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            names.add(norm(line.split("==")[0]))
    return names


def make(target: Path) -> Path:
    target = target.resolve()
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(target)], check=True)
    sources = [Path(p) for p in site.getsitepackages()]
    drop_files: set[Path] = set()
    drop = excluded()
    for dist in metadata.distributions():
        if norm(dist.metadata["Name"]) in drop:
            base = Path(dist.locate_file(""))
            for f in dist.files or []:
                parts = Path(f).parts
                if parts and parts[0] != "..":
                    drop_files.add(base / parts[0])
            drop_files.add(Path(dist._path))                    # its .dist-info folder
    view = target / "machine-site"
    view.mkdir(exist_ok=True)
    for src in sources:
        for entry in src.iterdir():
            if entry in drop_files or entry.suffix == ".pth" or entry.name.startswith("__editable__"):
                continue
            link = view / entry.name
            if not link.exists():
                link.symlink_to(entry)
    purelib = Path(subprocess.run([str(target / "bin" / "python"), "-c", "import sysconfig; "
                                   "print(sysconfig.get_paths()['purelib'])"], check=True, capture_output=True,
                                  text=True).stdout.strip())
    (purelib / "gpu-machine.pth").write_text(f"{view}\n")
    return target / "bin" / "python"


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: python benchmarks/simulate_gpu_machine.py FOLDER")
    print(make(Path(sys.argv[1])))
