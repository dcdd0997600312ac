"""The core3d message codec (docs/messages.md): a MessagePack map
``{"magic": "core3d", "type": NAME, "version": V, "body": BODY}``.

Images, depth maps and point buffers become numpy arrays (read-only views of the received
bytes; copy them to write). Every size a message declares is checked against the bytes present
before an array is shaped, so a damaged or hostile message is a :class:`CodecError`, never a
huge allocation.
"""

from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Tuple

import msgpack
import numpy as np

MAGIC = "core3d"


class CodecError(ValueError):
    """Bytes that are not a valid core3d message of the expected type."""


def _get(body: Dict[str, Any], name: str, kind, what: str):
    if not isinstance(body, dict) or name not in body:
        raise CodecError(f"{what}: field `{name}` is missing")
    value = body[name]
    if kind is float and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if kind is not None and not isinstance(value, kind):
        raise CodecError(f"{what}: field `{name}` has the wrong type ({type(value).__name__})")
    return value


def _uint(body, name, what) -> int:
    value = _get(body, name, int, what)
    if value < 0:
        raise CodecError(f"{what}: field `{name}` is negative")
    return value


def _array(data: bytes, dtype: str, what: str, count: Optional[int] = None) -> np.ndarray:
    width = np.dtype(dtype).itemsize
    if len(data) % width:
        raise CodecError(f"{what}: {len(data)} bytes is not a whole number of {dtype} values")
    if count is not None and len(data) != count * width:
        raise CodecError(f"{what}: {len(data) // width} values, expected {count}")
    return np.frombuffer(data, dtype)


def _f32_bytes(values) -> bytes:
    return np.ascontiguousarray(values, dtype="<f4").tobytes()


def _matrix(values, what: str) -> np.ndarray:
    if not isinstance(values, list) or len(values) != 16:
        raise CodecError(f"{what}: camera_to_world must hold 16 numbers")
    return np.array(values, dtype=np.float64).reshape(4, 4)


@dataclass
class Intrinsics:
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_body(cls, body) -> "Intrinsics":
        return cls(*(_get(body, k, float, "intrinsics") for k in ("fx", "fy", "cx", "cy")))

    def to_body(self):
        return {"fx": float(self.fx), "fy": float(self.fy), "cx": float(self.cx), "cy": float(self.cy)}


@dataclass
class Frame:
    """``core3d.Frame``: ``rgb`` is (height, width, 3) uint8, ``depth_m`` (height, width)
    float32 metres (0 = invalid), ``camera_to_world`` 4x4 float64 (OpenCV camera axes)."""

    TYPE = "core3d.Frame"
    VERSION = 1
    index: int
    timestamp_s: float
    rgb: np.ndarray
    depth_m: np.ndarray
    camera_to_world: np.ndarray
    intrinsics: Intrinsics
    source: str = ""

    @property
    def width(self) -> int:
        return int(self.depth_m.shape[1])

    @property
    def height(self) -> int:
        return int(self.depth_m.shape[0])

    @classmethod
    def from_body(cls, body) -> "Frame":
        what = "core3d.Frame"
        width, height = _uint(body, "width", what), _uint(body, "height", what)
        pixels = width * height
        rgb = _get(body, "rgb", bytes, what)
        if len(rgb) != pixels * 3:
            raise CodecError(f"{what}: rgb has {len(rgb)} bytes, expected {pixels * 3} for {width}x{height}")
        depth = _array(_get(body, "depth_m", bytes, what), "<f4", f"{what} depth_m", pixels)
        return cls(
            index=_uint(body, "index", what),
            timestamp_s=_get(body, "timestamp_s", float, what),
            rgb=np.frombuffer(rgb, np.uint8).reshape(height, width, 3),
            depth_m=depth.reshape(height, width),
            camera_to_world=_matrix(_get(body, "camera_to_world", list, what), what),
            intrinsics=Intrinsics.from_body(_get(body, "intrinsics", dict, what)),
            source=_get(body, "source", str, what),
        )

    def to_body(self):
        height, width = self.depth_m.shape
        if self.rgb.shape != (height, width, 3):
            raise CodecError(f"core3d.Frame: rgb is {self.rgb.shape}, depth is {self.depth_m.shape}")
        return {
            "index": int(self.index),
            "timestamp_s": float(self.timestamp_s),
            "width": int(width),
            "height": int(height),
            "rgb": np.ascontiguousarray(self.rgb, dtype=np.uint8).tobytes(),
            "depth_m": _f32_bytes(self.depth_m),
            "camera_to_world": [float(v) for v in np.asarray(self.camera_to_world).reshape(16)],
            "intrinsics": self.intrinsics.to_body(),
            "source": self.source,
        }


@dataclass
class Mask:
    """A class-agnostic mask: ``bbox`` = (x0, y0, x1, y1), half-open; ``bits`` one bit per
    pixel of the box, row-major, least significant bit first."""

    bbox: Tuple[int, int, int, int]
    bits: bytes
    area: int
    score: float = 1.0
    level: int = 0
    stability: Optional[float] = None

    @classmethod
    def from_array(cls, mask: np.ndarray, score: float = 1.0, level: int = 0) -> Optional["Mask"]:
        """The mask of the true pixels of a (height, width) boolean array; None when empty."""
        ys, xs = np.nonzero(mask)
        if len(xs) == 0:
            return None
        x0, x1, y0, y1 = int(xs.min()), int(xs.max()) + 1, int(ys.min()), int(ys.max()) + 1
        crop = np.ascontiguousarray(mask[y0:y1, x0:x1], dtype=bool)
        bits = np.packbits(crop.reshape(-1), bitorder="little").tobytes()
        return cls((x0, y0, x1, y1), bits, int(crop.sum()), score, level)

    def to_array(self, width: int, height: int) -> np.ndarray:
        """The mask as a (height, width) boolean array."""
        x0, y0, x1, y1 = self.bbox
        cells = (x1 - x0) * (y1 - y0)
        crop = np.unpackbits(np.frombuffer(self.bits, np.uint8), count=cells, bitorder="little")
        full = np.zeros((height, width), dtype=bool)
        full[y0:y1, x0:x1] = crop.reshape(y1 - y0, x1 - x0).astype(bool)
        return full

    @classmethod
    def from_body(cls, body, width: int, height: int) -> "Mask":
        what = "core3d.Mask"
        box = _get(body, "bbox", dict, what)
        x0, y0, x1, y1 = (_uint(box, k, what) for k in ("x0", "y0", "x1", "y1"))
        if not (x0 < x1 <= width and y0 < y1 <= height):
            raise CodecError(f"{what}: box {(x0, y0, x1, y1)} does not fit a {width}x{height} frame")
        bits = _get(body, "bits", bytes, what)
        expected = ((x1 - x0) * (y1 - y0) + 7) // 8
        if len(bits) != expected:
            raise CodecError(f"{what}: {len(bits)} bytes of bits, expected {expected}")
        level = _uint(body, "level", what)
        if level > 255:
            raise CodecError(f"{what}: level {level} does not fit a byte")
        stability = _get(body, "stability", float, what) if "stability" in body else None
        return cls(
            (x0, y0, x1, y1), bits, _uint(body, "area", what), _get(body, "score", float, what), level, stability
        )

    def to_body(self):
        x0, y0, x1, y1 = (int(v) for v in self.bbox)
        body = {
            "bbox": {"x0": x0, "y0": y0, "x1": x1, "y1": y1},
            "bits": bytes(self.bits),
            "area": int(self.area),
            "score": float(self.score),
            "level": int(self.level),
        }
        if self.stability is not None:
            body["stability"] = float(self.stability)
        return body


@dataclass
class MaskSet:
    """``core3d.MaskSet``: the masks of one frame, with the frame."""

    TYPE = "core3d.MaskSet"
    VERSION = 1
    frame: Frame
    masks: List[Mask] = field(default_factory=list)

    @classmethod
    def from_body(cls, body) -> "MaskSet":
        frame = Frame.from_body(_get(body, "frame", dict, cls.TYPE))
        masks = _get(body, "masks", list, cls.TYPE)
        return cls(frame, [Mask.from_body(m, frame.width, frame.height) for m in masks])

    def to_body(self):
        return {"frame": self.frame.to_body(), "masks": [m.to_body() for m in self.masks]}


@dataclass
class CameraView:
    frame_index: int
    width: int
    height: int
    intrinsics: Intrinsics
    camera_to_world: np.ndarray
    source: str = ""

    @classmethod
    def from_body(cls, body) -> "CameraView":
        what = "core3d.CameraView"
        return cls(
            _uint(body, "frame_index", what),
            _uint(body, "width", what),
            _uint(body, "height", what),
            Intrinsics.from_body(_get(body, "intrinsics", dict, what)),
            _matrix(_get(body, "camera_to_world", list, what), what),
            _get(body, "source", str, what),
        )

    def to_body(self):
        return {
            "frame_index": int(self.frame_index),
            "width": int(self.width),
            "height": int(self.height),
            "intrinsics": self.intrinsics.to_body(),
            "camera_to_world": [float(v) for v in np.asarray(self.camera_to_world).reshape(16)],
            "source": self.source,
        }


@dataclass
class Segment3D:
    """One 3D segment: ``points`` (n, 3) float32 world xyz, ``colors`` (n, 3) uint8."""

    mask: Mask
    points: np.ndarray
    colors: np.ndarray
    pixel_count: int
    mean_depth_m: float
    embedding: Optional[np.ndarray]
    semantic_weight: float
    source_mask: int
    touching: List[int]

    @classmethod
    def from_body(cls, body, width: int, height: int) -> "Segment3D":
        what = "core3d.Segment3D"
        points = _array(_get(body, "points", bytes, what), "<f4", f"{what} points")
        if len(points) % 3:
            raise CodecError(f"{what}: {len(points)} point coordinates is not a multiple of 3")
        colors = _get(body, "colors", bytes, what)
        if len(colors) != len(points):
            raise CodecError(f"{what}: {len(colors)} colour bytes for {len(points) // 3} points")
        embedding = body.get("embedding") if isinstance(body, dict) else None
        if embedding is not None:
            if not isinstance(embedding, bytes):
                raise CodecError(f"{what}: field `embedding` has the wrong type")
            embedding = _array(embedding, "<f4", f"{what} embedding")
        touching = _get(body, "touching", list, what)
        if not all(isinstance(t, int) and t >= 0 for t in touching):
            raise CodecError(f"{what}: `touching` must hold segment indices")
        return cls(
            Mask.from_body(_get(body, "mask", dict, what), width, height),
            points.reshape(-1, 3),
            np.frombuffer(colors, np.uint8).reshape(-1, 3),
            _uint(body, "pixel_count", what),
            _get(body, "mean_depth_m", float, what),
            embedding,
            _get(body, "semantic_weight", float, what),
            _uint(body, "source_mask", what),
            touching,
        )

    def to_body(self):
        return {
            "mask": self.mask.to_body(),
            "points": _f32_bytes(self.points),
            "colors": np.ascontiguousarray(self.colors, dtype=np.uint8).tobytes(),
            "pixel_count": int(self.pixel_count),
            "mean_depth_m": float(self.mean_depth_m),
            "embedding": None if self.embedding is None else _f32_bytes(self.embedding),
            "semantic_weight": float(self.semantic_weight),
            "source_mask": int(self.source_mask),
            "touching": [int(t) for t in self.touching],
        }


@dataclass
class Segments3D:
    TYPE = "core3d.Segments3D"
    VERSION = 1
    camera: CameraView
    segments: List[Segment3D]

    @classmethod
    def from_body(cls, body) -> "Segments3D":
        camera = CameraView.from_body(_get(body, "camera", dict, cls.TYPE))
        segments = _get(body, "segments", list, cls.TYPE)
        return cls(camera, [Segment3D.from_body(s, camera.width, camera.height) for s in segments])

    def to_body(self):
        return {"camera": self.camera.to_body(), "segments": [s.to_body() for s in self.segments]}


@dataclass
class FramedSegments:
    """``core3d.FramedSegments``: a frame's 3D segments with the frame (crop embedders' input)."""

    TYPE = "core3d.FramedSegments"
    VERSION = 1
    frame: Frame
    segments: Segments3D

    @classmethod
    def from_body(cls, body) -> "FramedSegments":
        return cls(
            Frame.from_body(_get(body, "frame", dict, cls.TYPE)),
            Segments3D.from_body(_get(body, "segments", dict, cls.TYPE)),
        )

    def to_body(self):
        return {"frame": self.frame.to_body(), "segments": self.segments.to_body()}


@dataclass
class EmbeddedMasks:
    """``core3d.EmbeddedMasks``: one L2-normalised float32 embedding and one w_s per mask."""

    TYPE = "core3d.EmbeddedMasks"
    VERSION = 1
    mask_set: MaskSet
    embeddings: List[np.ndarray]
    semantic_weights: List[float]
    model: str = ""

    @classmethod
    def from_body(cls, body) -> "EmbeddedMasks":
        what = cls.TYPE
        embeddings = _get(body, "embeddings", list, what)
        if not all(isinstance(e, bytes) for e in embeddings):
            raise CodecError(f"{what}: every embedding must be a byte string")
        weights = _get(body, "semantic_weights", list, what)
        return cls(
            MaskSet.from_body(_get(body, "mask_set", dict, what)),
            [_array(e, "<f4", f"{what} embedding") for e in embeddings],
            [float(w) for w in weights],
            _get(body, "model", str, what),
        )

    def to_body(self):
        return {
            "mask_set": self.mask_set.to_body(),
            "embeddings": [_f32_bytes(e) for e in self.embeddings],
            "semantic_weights": [float(w) for w in self.semantic_weights],
            "model": self.model,
        }


@dataclass
class RawMessage:
    """A message of a type this package has no class for: its body as decoded MessagePack."""

    type: str
    version: int
    body: Any

    def to_body(self):
        return self.body


TYPES = {cls.TYPE: cls for cls in (Frame, MaskSet, Segments3D, FramedSegments, EmbeddedMasks)}


def peek(data: bytes) -> Tuple[str, int, Any]:
    """The type, version and raw body of an encoded message."""
    try:
        envelope = msgpack.unpackb(data, raw=False, strict_map_key=True)
    except Exception as error:  # msgpack raises several exception types on bad input
        raise CodecError(f"not a MessagePack message: {error}") from None
    if not isinstance(envelope, dict) or envelope.get("magic") != MAGIC:
        raise CodecError("not a core3d message (no `magic: core3d` envelope)")
    kind, version = envelope.get("type"), envelope.get("version")
    if not isinstance(kind, str) or not isinstance(version, int) or "body" not in envelope:
        raise CodecError("a core3d envelope needs `type`, `version` and `body`")
    return kind, version, envelope["body"]


def decode(data: bytes, expected: str):
    """Decodes a message that must be of type ``expected`` (e.g. ``"core3d.Frame"``)."""
    kind, version, body = peek(data)
    if kind != expected:
        raise CodecError(f"expected a `{expected}` message, found `{kind}`")
    cls = TYPES.get(kind)
    if cls is None:
        return RawMessage(kind, version, body)
    if version != cls.VERSION:
        raise CodecError(f"`{kind}` version {version} is not supported (this package reads version {cls.VERSION})")
    if not isinstance(body, dict):
        raise CodecError(f"`{kind}`: the body must be a map")
    try:
        return cls.from_body(body)
    except CodecError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, OverflowError) as error:
        # numpy's conversions of a body whose fields have the right container type but wrong
        # contents (e.g. camera_to_world holding strings or lists): still a bad message.
        raise CodecError(f"`{kind}`: malformed body ({type(error).__name__}: {error})") from None


def encode(message) -> bytes:
    """Encodes a message object (one of this module's classes, or a :class:`RawMessage`)."""
    if isinstance(message, RawMessage):
        kind, version = message.type, message.version
    else:
        kind, version = type(message).TYPE, type(message).VERSION
    envelope = {"magic": MAGIC, "type": kind, "version": version, "body": message.to_body()}
    return msgpack.packb(envelope, use_bin_type=True)


def type_name(message) -> str:
    return message.type if isinstance(message, RawMessage) else type(message).TYPE
