#!/usr/bin/env bash
# The GPU check (issue: speed): install medoe with JAX for CUDA and torch 2.13.0 from PyPI (a CUDA build on
# Linux), then print Overcooked, football and Chainball speeds on the GPU and whether a short run matches the
# CPU's. Under 5 minutes on one GPU. Usage: bash benchmarks/gpu_check.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || true
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/pip install -q -e '.[cuda,football]'
.venv/bin/python -c "import jax, torch; print('jax', jax.__version__, jax.devices(), '| torch', torch.__version__, 'cuda', torch.cuda.is_available())"
timeout 290 .venv/bin/python benchmarks/gpu_check.py --device gpu "$@"
