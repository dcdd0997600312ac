"""Counts the samples of every core3d data key a Zenoh peer can see, for tests/it/distributed.rs.

Usage: spy.py GRAPH ENDPOINT...  Connects to each endpoint (retrying until it is up),
subscribes to core3d/GRAPH/data/**, prints READY, and when its stdin closes prints one JSON
object: key -> number of samples."""

import json
import sys
import threading

import zenoh
from core3d_operator.node import zenoh_config

graph, endpoints = sys.argv[1], sys.argv[2:]
config = zenoh_config([], endpoints)
config.insert_json5("connect/retry", "{period_init_ms: 50, period_max_ms: 100, period_increase_factor: 1}")
session = zenoh.open(config)
counts = {}
lock = threading.Lock()


def on_sample(sample):
    with lock:
        key = str(sample.key_expr)
        counts[key] = counts.get(key, 0) + 1


subscriber = session.declare_subscriber(f"core3d/{graph}/data/**", on_sample)
print("READY", flush=True)
sys.stdin.read()
with lock:
    print(json.dumps(counts, sort_keys=True), flush=True)
session.close()
