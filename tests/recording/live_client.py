"""A Foxglove WebSocket client (the `websockets` package, an independent WebSocket
implementation) for the live-view test: connects to ws://ADDR with the foxglove.websocket.v1
subprotocol (retrying until the server is up), subscribes to TOPIC once advertised, and prints
one JSON line per point cloud it receives (decoded with the published protobuf schema, with a
digest of its bytes), until the server closes the connection at the end of the run.

    python live_client.py ADDR TOPIC
"""
import hashlib
import json
import struct
import sys
import time

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

import foxglove_schemas_protobuf.PointCloud_pb2 as cloud_pb2


def main():
    address, topic = sys.argv[1], sys.argv[2]
    deadline = time.time() + 60
    while True:
        try:
            socket = connect(f"ws://{address}", subprotocols=["foxglove.websocket.v1"], open_timeout=5,
                             max_size=None)
            break
        except OSError:
            if time.time() > deadline:
                raise
            time.sleep(0.1)
    with socket:
        assert socket.subprotocol == "foxglove.websocket.v1", socket.subprotocol
        info = None
        channel = None
        while True:
            try:
                message = socket.recv(timeout=120)
            except ConnectionClosed:
                return
            if isinstance(message, str):
                request = json.loads(message)
                if request["op"] == "serverInfo":
                    info = request
                elif request["op"] == "advertise":
                    for advertised in request["channels"]:
                        if advertised["topic"] == topic and channel is None:
                            channel = advertised
                            socket.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": 7, "channelId": advertised["id"]}]}))
                continue
            opcode, subscription, log_time = struct.unpack_from("<BIQ", message)
            assert opcode == 1 and subscription == 7, (opcode, subscription)
            cloud = cloud_pb2.PointCloud.FromString(message[13:])
            print(json.dumps({"server": info["name"], "schema": channel["schemaName"],
                              "points": len(cloud.data) // cloud.point_stride,
                              "frame_id": cloud.frame_id, "log_time": log_time,
                              "digest": hashlib.sha256(cloud.data).hexdigest()}), flush=True)


if __name__ == "__main__":
    main()
