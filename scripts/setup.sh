#!/usr/bin/env bash
# Set up a fresh Debian machine for simworld + cross: headless GL (Mesa EGL, OSMesa fallback),
# optionally Chromium (the report's browser check),
# a virtual environment in .venv, the local CPU build of torch, then this package.
set -euo pipefail
cd "$(dirname "$0")/.."

if command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  need=""
  for p in libegl1 libegl-mesa0 libgl1-mesa-dri libgl1 libopengl0 libosmesa6; do
    dpkg -s "$p" >/dev/null 2>&1 || need="$need $p"
  done
  updated=""
  if [ -n "$need" ]; then
    echo "[setup] apt-get install$need"
    $SUDO apt-get update -qq && updated=1
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq $need >/dev/null
  fi
  # optional: headless Chromium for the report's browser check (cross report --check and
  # tests/test_report.py, which skip without it)
  if ! command -v chromium >/dev/null 2>&1 && [ "${SIMWORLD_NO_CHROMIUM:-}" != 1 ]; then
    echo "[setup] apt-get install chromium (optional: the report's browser check)"
    { [ -n "$updated" ] || $SUDO apt-get update -qq; } && \
      DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null 2>&1 \
      || echo "[setup] chromium could not be installed; the browser checks will be skipped"
  fi
fi

PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
. .venv/bin/activate
python -m pip install -q --upgrade pip
# torch==2.13.0 resolves to the CPU wheel that lies on this machine's disk; a bare `torch`
# would pull a multi-GB CUDA build. Installed first so the package's `torch>=2.2` is satisfied.
python -m pip install -q torch==2.13.0
python -m pip install -q -e ".[test]"
python -c "import simworld, cross, torch, mujoco; print('[setup] ok: torch', torch.__version__, 'mujoco', mujoco.__version__)"
