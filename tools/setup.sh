#!/usr/bin/env bash
# Creates .venv (Python 3.11) with Luxmap's pinned dependencies. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null 2>&1 || PY=python3
"$PY" -c 'import sys; assert sys.version_info[:2] == (3, 11), "Luxmap needs Python 3.11 (Blender 5.0 uses it)"'
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e ".[dev]"
.venv/bin/python -c 'import luxmap.core as core, embreex, scipy, bpy; print("luxmap", core.__version__, "ready: bpy", bpy.app.version_string)'
