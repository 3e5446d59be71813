#!/usr/bin/env bash
# Create (or reuse) the project's virtual environment and install lerobot_tdp with its test extra.
# lerobot 0.6.x needs Python >= 3.12: this finds one (PATH, then pyenv) or says what to install.
# Usage: bash examples/setup.sh   (VENV=path to choose where; default .venv at the repository root)
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}

python_ok() { "$1" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' 2>/dev/null; }

find_python() {
  local candidates=(python3.12 python3.13 python3.14 python3)
  for c in "${candidates[@]}"; do
    if command -v "$c" >/dev/null 2>&1 && python_ok "$(command -v "$c")"; then command -v "$c"; return 0; fi
  done
  local root=${PYENV_ROOT:-$HOME/.pyenv}
  for p in "$root"/versions/3.1[2-9]*/bin/python3; do
    if [ -x "$p" ] && python_ok "$p"; then echo "$p"; return 0; fi
  done
  return 1
}

if [ -x "$VENV/bin/python" ] && python_ok "$VENV/bin/python"; then
  echo "setup: reusing $VENV ($("$VENV/bin/python" --version))"
else
  if ! PY=$(find_python); then
    echo "setup: error: no Python >= 3.12 found (lerobot 0.6.x requires it)." >&2
    echo "setup: install one (e.g. 'pyenv install 3.12' or your distribution's python3.12) and re-run." >&2
    exit 1
  fi
  echo "setup: creating $VENV with $PY ($("$PY" --version))"
  rm -rf "$VENV"
  "$PY" -m venv "$VENV"
fi
# Headless MuJoCo rendering (tactile task cameras, rollout videos) uses EGL: Debian's libegl1 + libgl1-mesa-dri.
if command -v dpkg >/dev/null 2>&1 && ! dpkg -s libegl1 libgl1-mesa-dri >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing libegl1 libgl1-mesa-dri (headless MuJoCo rendering)"
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libgl1-mesa-dri >/dev/null
  else
    echo "setup: warning: libegl1 / libgl1-mesa-dri missing; camera rendering needs them (apt-get install libegl1 libgl1-mesa-dri)." >&2
  fi
fi
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[test]"
# Rollout videos and MuJoCo rendering need no display; report what lerobot will decode with.
"$VENV/bin/python" - <<'PY'
import importlib.metadata as md
print("setup: installed", ", ".join(f"{n} {md.version(n)}" for n in ("lerobot_policy_tdp", "lerobot", "torch", "gym-pusht", "mujoco")))
PY
