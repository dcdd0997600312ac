"""core3d operators in Python: a Python function becomes a node of a distributed core3d graph.

    from core3d_operator import operator, main, MaskSet

    @operator(inputs={"frames": "core3d.Frame"}, outputs={"masks": "core3d.MaskSet"})
    def masks(frame, context):
        return MaskSet(frame, [...])

    if __name__ == "__main__":
        main(masks)   # --graph FILE --node ID --connect tcp/HOST:PORT ...

See python/README.md, docs/distributed.md (the protocol) and docs/messages.md (the codec).
"""

from .codec import (
    CameraView,
    CodecError,
    EmbeddedMasks,
    Frame,
    FramedSegments,
    Intrinsics,
    Mask,
    MaskSet,
    RawMessage,
    Segment3D,
    Segments3D,
    decode,
    encode,
)
from .graph import GraphError, plan
from .node import Context, Node, RunError, main, operator, run, zenoh_config

__all__ = [
    "CameraView", "CodecError", "Context", "EmbeddedMasks", "Frame", "FramedSegments",
    "GraphError", "Intrinsics", "Mask", "MaskSet", "Node", "RawMessage", "RunError",
    "Segment3D", "Segments3D", "decode", "encode", "main", "operator", "plan", "run",
    "zenoh_config",
]
