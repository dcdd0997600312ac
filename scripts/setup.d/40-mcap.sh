#!/usr/bin/env bash
# MCAP recording (issue 11): libzstd-dev lets zstd-sys link the system library instead of
# compiling zstd (set ZSTD_SYS_USE_PKG_CONFIG=1 to use it), and the independent MCAP
# writers/readers the recording tests compare against: the official Python `mcap` reader and
# writer, `mcap-ros2-support` (ROS 2 CDR messages, as `ros2 bag record` writes them) and
# `foxglove-sdk` (Foxglove's well-known schemas) and `foxglove-schemas-protobuf` (the published
# protobuf schemas, to decode the recorded Foxglove channels independently) and `websockets`
# (an independent WebSocket client for the live-view test).
set -euo pipefail
# Optional (only a build-time saving), so a machine without apt access still provisions.
if ! dpkg -s libzstd-dev >/dev/null 2>&1; then
    say "installing libzstd-dev (optional)"
    { apt-get update -qq && apt-get install -y -qq libzstd-dev; } || say "libzstd-dev not installed; zstd-sys will compile zstd"
fi
py="$CORE3D_VENV/bin/python"
if ! "$py" -c 'import mcap, mcap_ros2, foxglove, foxglove_schemas_protobuf, websockets' >/dev/null 2>&1; then
    say "installing mcap, mcap-ros2-support, foxglove-sdk into $CORE3D_VENV"
    "$py" -m pip install --quiet 'mcap>=1.2' 'mcap-ros2-support>=0.5' 'foxglove-sdk>=0.10' foxglove-schemas-protobuf websockets numpy pillow
fi
