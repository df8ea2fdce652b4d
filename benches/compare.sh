#!/usr/bin/env bash
# relic side by side with trimesh, NumPy, pymeshlab, point-cloud-utils, fcpw and Blender (timed),
# and with zstd and git (store size only), on the same generated data, in interleaved rounds;
# prints one table. Installs nothing unless asked.
#
#   bash benches/compare.sh [--vertices N] [--rounds R] [--venv DIR] [--python PY]
#                           [--blender PATH] [--bpy-python PY] [--keep DIR]
#
# The Python peers: python3 -m venv V && V/bin/pip install trimesh numpy pymeshlab point-cloud-utils
# fcpw, then --venv V (or --python V/bin/python). `--venv DIR` creates and fills DIR only when it
# does not exist. RELIC=path/to/relic uses that binary; otherwise compare.py, once it has checked
# the arguments (a bad one is exit 2 before anything runs), builds one with
# `cargo build --release --locked`.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
command -v python3 >/dev/null || { echo "compare: python3 (3.11) is needed" >&2; exit 2; }
exec python3 "$here/compare.py" "$@"
