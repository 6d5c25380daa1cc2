# Sourced by gpu_check.sh and gpu_study.sh: the interpreter they run (py: $PYTHON, else this checkout's
# .venv/bin/python, else python3) and an environment in which no package registry can be reached (no pip
# configuration, no index, every proxy on a closed port), as on the borrowed GPU machine.
py=${PYTHON:-}
if [ -z "$py" ]; then
  if [ -x .venv/bin/python ]; then py=.venv/bin/python; else py=python3; fi
fi
export PIP_CONFIG_FILE=/dev/null PIP_NO_INDEX=1 PIP_FIND_LINKS= PIP_DISABLE_PIP_VERSION_CHECK=1
export http_proxy=http://127.0.0.1:9 https_proxy=http://127.0.0.1:9 HTTP_PROXY=http://127.0.0.1:9 \
       HTTPS_PROXY=http://127.0.0.1:9 no_proxy= NO_PROXY=
export PYTHONUNBUFFERED=1 PYTHONDONTWRITEBYTECODE=1
# JAX would take 75% of the GPU's memory at start; vmas (torch) shares the GPU in the football section
export XLA_PYTHON_CLIENT_PREALLOCATE=false
site=${MEDOE_GPU_SITE:-${TMPDIR:-/tmp}/medoe-gpu-site}
