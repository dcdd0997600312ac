#!/usr/bin/env bash
# Python packages the model tests use as the independent side: `onnx` (tools/make_test_models.py
# builds the tiny test models with it), `onnxruntime` (reference outputs on the same tensors) and
# numpy, and Pillow (the independent resize the crop preprocessing is checked against).
# Installed into the project venv; nothing here is a dependency of core3d itself.
set -euo pipefail
venv="${CORE3D_VENV:?run through scripts/setup}"
py="$venv/bin/python"
if "$py" -c 'import onnx, onnxruntime, numpy, PIL' >/dev/null 2>&1; then
    say "python onnx + onnxruntime + numpy + pillow already in $venv"
    exit 0
fi
say "installing onnx, onnxruntime, numpy, pillow into $venv"
"$py" -m pip install --quiet "onnx==1.23.*" "onnxruntime==1.31.1" "numpy<3" pillow
