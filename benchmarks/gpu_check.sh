#!/usr/bin/env bash
# The GPU check in one call, offline (benchmarks/README.md, "The GPU check"):
#
#   bash benchmarks/gpu_check.sh [--device gpu|cpu] [--quick] [--out DIR] [--wheels DIR] [--budget-s S]
#                                [--sections a,b,...]
#
# 1. takes the interpreter as it is ($PYTHON; else .venv/bin/python when this checkout has one; else python3):
#    its JAX (torch and vmas are not needed: football runs on JAX); medoe itself from this checkout's src/ (nothing is installed from the checkout);
# 2. installs, offline, only what that interpreter lacks, from the wheel folder (--wheels, default .whl; made by
#    benchmarks/prepare_gpu_wheels.sh) into a folder of its own, with pip's configuration ignored, no index and
#    every proxy on a closed port: no registry is reached, or the install fails;
# 3. prints every version and runs benchmarks/gpu_check.py, which writes its results under --out (default
#    gpu-check-out): environment.json, gpu-check.json, gpu-check.md, plan-overcooked.txt, plan-football.txt and
#    log.txt (all that was printed): six files.
# Full: about 8 minutes on one GPU (--budget-s 460 for the measurements); --device cpu --quick: under 3 minutes.
set -uo pipefail
cd "$(dirname "$0")/.."
out=gpu-check-out wheels=.whl device=gpu
args=()
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --out=*) out=${1#--out=}; shift ;;
    --wheels) wheels=$2; shift 2 ;;
    --wheels=*) wheels=${1#--wheels=}; shift ;;
    --device) device=$2; args+=("$1" "$2"); shift 2 ;;
    --device=*) device=${1#--device=}; args+=("$1"); shift ;;
    *) args+=("$1"); shift ;;
  esac
done
source benchmarks/offline_env.sh
mkdir -p "$out" || exit 1
rm -f "$out"/gpu-check.json "$out"/gpu-check.md "$out"/plan-*.txt "$out"/environment.json
log="$out/log.txt"
{
  echo "gpu check: $(date -u '+%Y-%m-%d %H:%M:%S UTC') on $(hostname), interpreter $py ($("$py" -c 'import sys; print(sys.version.split()[0])' 2>&1))"
  if [ "$device" = gpu ]; then
    nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv,noheader \
      || echo "gpu check: nvidia-smi found no GPU"
  fi
  lscpu 2>/dev/null | grep -m1 'Model name' || true
  "$py" benchmarks/gpu_env.py --wheels "$wheels" --site "$site" --out "$out" || exit $?
  export PYTHONPATH="$site:$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
  limit=540; case " ${args[*]-} " in *" --quick "*) limit=240 ;; esac
  timeout -k 10 "$limit" "$py" benchmarks/gpu_check.py --out "$out" "${args[@]}"
} 2>&1 | tee "$log"
exit "${PIPESTATUS[0]}"
