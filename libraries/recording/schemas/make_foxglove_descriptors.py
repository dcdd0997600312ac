"""Writes the FileDescriptorSet of each Foxglove well-known schema core3d records, from the
published `foxglove-schemas-protobuf` package (MIT). The MCAP spec stores a protobuf channel's
schema as a FileDescriptorSet of the message's file and its dependencies.

    .venv/bin/pip install foxglove-schemas-protobuf
    .venv/bin/python libraries/recording/schemas/make_foxglove_descriptors.py
"""
import importlib
import pathlib

from google.protobuf import descriptor_pb2

NAMES = ["RawImage", "CameraCalibration", "FrameTransform", "PointCloud", "SceneUpdate"]
here = pathlib.Path(__file__).parent


def add_file(file_descriptor, out, seen):
    if file_descriptor.name in seen:
        return
    for dependency in file_descriptor.dependencies:
        add_file(dependency, out, seen)
    seen.add(file_descriptor.name)
    proto = descriptor_pb2.FileDescriptorProto()
    file_descriptor.CopyToProto(proto)
    out.file.append(proto)


for name in NAMES:
    module = importlib.import_module(f"foxglove_schemas_protobuf.{name}_pb2")
    descriptor_set = descriptor_pb2.FileDescriptorSet()
    add_file(getattr(module, name).DESCRIPTOR.file, descriptor_set, set())
    (here / f"foxglove.{name}.bin").write_bytes(descriptor_set.SerializeToString())
    print(name, len(descriptor_set.file), "files")
