"""Reads an MCAP file with the official Python `mcap` reader and decodes its Foxglove channels
with the published protobuf schemas (`foxglove-schemas-protobuf`); prints a JSON summary for
the recording tests: per topic the schema, encodings, message count, log times, and what the
first and the last decoded message hold.

    python read_recording.py FILE.mcap
"""
import json
import sys

from mcap.reader import make_reader

import foxglove_schemas_protobuf.CameraCalibration_pb2 as calibration_pb2
import foxglove_schemas_protobuf.FrameTransform_pb2 as transform_pb2
import foxglove_schemas_protobuf.PointCloud_pb2 as cloud_pb2
import foxglove_schemas_protobuf.RawImage_pb2 as image_pb2
import foxglove_schemas_protobuf.SceneUpdate_pb2 as scene_pb2

DECODERS = {
    "foxglove.RawImage": image_pb2.RawImage,
    "foxglove.CameraCalibration": calibration_pb2.CameraCalibration,
    "foxglove.FrameTransform": transform_pb2.FrameTransform,
    "foxglove.PointCloud": cloud_pb2.PointCloud,
    "foxglove.SceneUpdate": scene_pb2.SceneUpdate,
}


def describe(schema, message):
    if schema == "foxglove.RawImage":
        return {"width": message.width, "height": message.height, "encoding": message.encoding,
                "bytes": len(message.data), "step": message.step}
    if schema == "foxglove.CameraCalibration":
        return {"K": list(message.K), "width": message.width}
    if schema == "foxglove.FrameTransform":
        t, q = message.translation, message.rotation
        return {"parent": message.parent_frame_id, "child": message.child_frame_id,
                "translation": [t.x, t.y, t.z], "rotation": [q.x, q.y, q.z, q.w]}
    if schema == "foxglove.PointCloud":
        return {"points": len(message.data) // message.point_stride, "stride": message.point_stride,
                "fields": [f.name for f in message.fields], "frame_id": message.frame_id}
    if schema == "foxglove.SceneUpdate":
        return {"entities": len(message.entities),
                "labels": [e.texts[0].text for e in message.entities if e.texts]}
    return {}


def main():
    topics = {}
    with open(sys.argv[1], "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, message in reader.iter_messages():
            entry = topics.setdefault(channel.topic, {
                "schema": schema.name if schema else "", "schema_encoding": schema.encoding if schema else "",
                "message_encoding": channel.message_encoding, "count": 0, "first": None,
                "log_times": []})
            entry["count"] += 1
            entry["log_times"].append(message.log_time)
            decoder = DECODERS.get(entry["schema"])
            if decoder is not None:
                entry["last"] = describe(entry["schema"], decoder.FromString(message.data))
            else:
                entry["last"] = {"envelope_prefix": message.data[:40].hex()}
            if entry["first"] is None:
                entry["first"] = entry["last"]
    compressions = sorted({index.compression for index in summary.chunk_indexes})
    print(json.dumps({"topics": topics, "statistics_messages": summary.statistics.message_count,
                      "chunks": len(summary.chunk_indexes), "chunk_compressions": compressions}))


if __name__ == "__main__":
    main()
