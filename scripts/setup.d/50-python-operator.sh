#!/usr/bin/env bash
# Python operators (issue 10): the `core3d_operator` package in python/ (editable install) and
# what it needs, pinned: `eclipse-zenoh` at the Zenoh version of core3d's Cargo.lock (same
# protocol), `msgpack` (the codec), `numpy`, `pyyaml` (it reads the graph file). The test
# tests/it/distributed_python.rs runs python/examples/depth_bands.py with this venv.
set -euo pipefail
root="${CORE3D_ROOT:?run through scripts/setup}"
py="${CORE3D_VENV:?run through scripts/setup}/bin/python"
ZENOH_VERSION="1.10.2"
if "$py" - "$ZENOH_VERSION" >/dev/null 2>&1 <<'PY'
import sys, importlib.metadata as m
import zenoh, msgpack, numpy, yaml, core3d_operator
assert m.version("eclipse-zenoh") == sys.argv[1]
PY
then
    say "core3d_operator + eclipse-zenoh $ZENOH_VERSION already in $CORE3D_VENV"
    exit 0
fi
say "installing eclipse-zenoh $ZENOH_VERSION, msgpack, numpy, pyyaml and python/ (core3d_operator) into $CORE3D_VENV"
"$py" -m pip install --quiet "eclipse-zenoh==$ZENOH_VERSION" "msgpack==1.2.4" "numpy==2.4.6" "pyyaml==6.0.3"
"$py" -m pip install --quiet -e "$root/python"
