#!/usr/bin/env bash
# Prepare the wheel folder the GPU check carries (default .whl, which git ignores): every distribution of
# benchmarks/gpu_wheels.txt, as a wheel for Python 3.12 on manylinux x86-64 (all of them are pure Python, so
# the same files serve any Python >= 3.10 and any CPU). Needs a registry (PyPI); run it here, not there.
# Usage: bash benchmarks/prepare_gpu_wheels.sh [DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
dir=${1:-.whl}
py=${PYTHON:-$( [ -x .venv/bin/python ] && echo .venv/bin/python || echo python3 )}
mkdir -p "$dir"
mapfile -t reqs < <(sed -e 's/#.*//' -e 's/[[:space:]]//g' -e '/^$/d' benchmarks/gpu_wheels.txt)
rm -f "$dir"/*.whl
binary=() source=()
for r in "${reqs[@]}"; do
  case "${r%%==*}" in vmas|gym) source+=("$r") ;; *) binary+=("$r") ;; esac    # sdist-only on PyPI
done
"$py" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
  --platform manylinux_2_28_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
  -d "$dir" "${binary[@]}"
[ ${#source[@]} -eq 0 ] || "$py" -m pip wheel -q --no-deps -w "$dir" "${source[@]}"
n=$(ls "$dir"/*.whl | wc -l)
if [ "$n" -ne "${#reqs[@]}" ]; then echo "expected ${#reqs[@]} wheels in $dir, found $n" >&2; exit 1; fi
for w in "$dir"/*.whl; do
  case "$w" in *-py3-none-any.whl|*-py2.py3-none-any.whl) ;; *) echo "not pure Python: $w" >&2; exit 1 ;; esac
done
echo "$n wheels in $dir ($(du -sh "$dir" | cut -f1)): $(cd "$dir" && ls *.whl | tr '\n' ' ')"
