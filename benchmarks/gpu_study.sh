#!/usr/bin/env bash
# A whole reproduction at the paper's budget in one call on the borrowed GPU machine, offline
# (benchmarks/README.md, "The paper budget in one GPU call"):
#
#   bash benchmarks/gpu_study.sh ENV [--device gpu|cpu|auto] [--budget paper|quick|cpu] [--limit-s S]
#                                    [--out DIR] [--work DIR] [--wheels DIR] [--steps a,b,...]
#
# 1. makes the interpreter able to run medoe from this checkout without a registry, as gpu_check.sh does
#    (benchmarks/gpu_env.py: its own JAX, no torch or vmas; only what it lacks, from the wheel folder --wheels, default
#    .whl; pip with no index, no configuration and every proxy on a closed port);
# 2. runs benchmarks/gpu_study.py: the calibrated plan, then `medoe reproduce ENV`'s work step by step in the
#    order the claims ledger needs it, each step started only if its estimate fits before --limit-s (default
#    570 s: one 10-minute command), then `medoe report` on what finished;
# 3. leaves at most 8 files in --out (default gpu-study-out): report.md, figure3.png, figure4.png,
#    figure5-ENV.png, results.csv.gz, plan.txt (the plan, the steps reached and not reached), log.txt and
#    environment.json. The training folders stay in --work (default gpu-study-work beside --out).
# On this CPU: bash benchmarks/gpu_study.sh overcooked --device cpu --budget quick
set -uo pipefail
cd "$(dirname "$0")/.."
out=gpu-study-out wheels=.whl limit=570
args=()
[ $# -gt 0 ] && case "$1" in -*) ;; *) args+=("$1"); shift ;; esac
while [ $# -gt 0 ]; do
  case "$1" in
    --out) out=$2; shift 2 ;;
    --out=*) out=${1#--out=}; shift ;;
    --wheels) wheels=$2; shift 2 ;;
    --wheels=*) wheels=${1#--wheels=}; shift ;;
    --limit-s) limit=$2; shift 2 ;;
    --limit-s=*) limit=${1#--limit-s=}; shift ;;
    *) args+=("$1"); shift ;;
  esac
done
source benchmarks/offline_env.sh
mkdir -p "$out" || exit 1
log="$out/log.txt"
export MEDOE_CALIBRATION_S=${MEDOE_CALIBRATION_S:-90}
{
  echo "gpu study: $(date -u '+%Y-%m-%d %H:%M:%S UTC') on $(hostname), interpreter $py ($("$py" -c 'import sys; print(sys.version.split()[0])' 2>&1))"
  command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
  lscpu 2>/dev/null | grep -m1 'Model name' || true
  "$py" benchmarks/gpu_env.py --label "gpu study" --wheels "$wheels" --site "$site" --out "$out" || exit $?
  export PYTHONPATH="$site:$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
  # the study stops itself before the limit; this is the backstop
  timeout -k 10 "$(( ${limit%.*} + 20 ))" "$py" benchmarks/gpu_study.py "${args[@]}" --out "$out" --limit-s "$limit"
} 2>&1 | tee "$log"
exit "${PIPESTATUS[0]}"
