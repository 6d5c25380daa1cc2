#!/usr/bin/env bash
# Builds a side virtual environment holding the football paper's own VMAS fork (efosong's
# VectorizedMultiAgentSimulator at tag aamas24: vmas 1.2.11 plus the fork's changes), for
# benchmarks/football_fork_driver.py. The fork is GPL-3.0: it is only extracted outside the repository and
# installed into the side venv, never copied into this project.
#
#   bash benchmarks/football_fork_venv.sh DIR      # -> DIR/src (the fork), DIR/venv; prints the python path
#
# FORK_REPO (required): a git directory holding the fork's tag aamas24 (a clone of efosong/VectorizedMultiAgentSimulator).
# Idempotent: an existing DIR/src or DIR/venv is kept, and pip skips what is already installed.
set -euo pipefail

DIR=${1:?usage: football_fork_venv.sh DIR}
FORK_REPO=${FORK_REPO:?set FORK_REPO to a git directory holding efosong/VectorizedMultiAgentSimulator (tag aamas24)}
TAG=aamas24
mkdir -p "$DIR"
DIR=$(cd "$DIR" && pwd)

if [ ! -f "$DIR/src/setup.py" ]; then
    echo "extracting $TAG of $FORK_REPO into $DIR/src" >&2
    rm -rf "$DIR/src.tmp"
    mkdir -p "$DIR/src.tmp"
    git -C "$FORK_REPO" archive "$TAG" | tar -x -C "$DIR/src.tmp"
    mv "$DIR/src.tmp" "$DIR/src"
fi

# The fork's football scenario renders its DoE classifier's output with RENDER_DOE = True, which imports
# a package (fst) that the fork does not ship; switch it off in the extracted copy.
FOOTBALL="$DIR/src/vmas/scenarios/football.py"
sed -i 's/^RENDER_DOE = True/RENDER_DOE = False/' "$FOOTBALL"
grep -q '^RENDER_DOE = False' "$FOOTBALL" || { echo "could not switch off RENDER_DOE in $FOOTBALL" >&2; exit 1; }

if [ ! -x "$DIR/venv/bin/python" ]; then
    echo "creating $DIR/venv" >&2
    python3 -m venv "$DIR/venv"
fi
PY="$DIR/venv/bin/python"

# The fork's own requirements: setup.py's list plus gym (requirements.txt), which vmas 1.2.11 imports at
# start (vmas/simulator/environment/gym.py); torch pinned as in the project's football extra.
"$PY" -m pip install -q torch==2.13.0 numpy gymnasium 'pyglet<=1.5.27' six gym==0.26.2
if ! "$PY" -m pip show -q vmas >/dev/null 2>&1; then
    "$PY" -m pip install -q --no-deps -e "$DIR/src"
fi

"$PY" -c "import vmas, torch; from vmas.scenarios.football import Scenario; \
import sys, importlib.metadata as m; print('vmas', m.version('vmas'), 'from', vmas.__file__, '| torch', torch.__version__, file=sys.stderr)"
echo "$PY"
