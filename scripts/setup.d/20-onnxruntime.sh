#!/usr/bin/env bash
# The ONNX Runtime shared library for the model operators (crate core3d-models, ort load-dynamic).
# It comes from the PyPI `onnxruntime` wheel (the .so inside depends only on libc/libstdc++/libm,
# not on Python) and lands in <repo>/.cache/onnxruntime/, where core3d looks when ORT_DYLIB_PATH
# is not set. Idempotent: nothing is fetched when the library is already there.
set -euo pipefail
ORT_VERSION="1.31.1"
root="${CORE3D_ROOT:?run through scripts/setup}"
dest="$root/.cache/onnxruntime"
lib="$dest/libonnxruntime.so.$ORT_VERSION"
if [[ -f "$lib" ]]; then
    say "onnxruntime $ORT_VERSION already in $dest"
    exit 0
fi
mkdir -p "$dest"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
say "fetching the onnxruntime $ORT_VERSION wheel (for its shared library)"
python3 -m pip download --quiet --no-deps --only-binary=:all: --python-version 3.12 \
    --platform manylinux_2_28_x86_64 "onnxruntime==$ORT_VERSION" -d "$tmp"
wheel="$(ls "$tmp"/onnxruntime-"$ORT_VERSION"-*.whl)"
python3 - "$wheel" "$dest" <<'PY'
import sys, zipfile, os
wheel, dest = sys.argv[1], sys.argv[2]
with zipfile.ZipFile(wheel) as archive:
    names = [n for n in archive.namelist() if os.path.basename(n).startswith("libonnxruntime.so")]
    if not names:
        sys.exit(f"no libonnxruntime.so in {wheel}")
    for name in names:
        target = os.path.join(dest, os.path.basename(name))
        with archive.open(name) as src, open(target + ".part", "wb") as out:
            out.write(src.read())
        os.replace(target + ".part", target)
PY
[[ -f "$lib" ]] || { echo "setup: $lib missing after unpacking $wheel" >&2; exit 1; }
say "onnxruntime $ORT_VERSION installed: $lib"
