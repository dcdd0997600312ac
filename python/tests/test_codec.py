"""Hand-computed checks of the codec, the wire framing and the depth-band example."""

import os
import struct
import sys
import unittest

import msgpack
import numpy as np

from core3d_operator import CodecError, Frame, Intrinsics, Mask, MaskSet, decode, encode
from core3d_operator import wire

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "examples"))
from depth_bands import depth_bands  # noqa: E402


def frame(depth, rgb=None):
    depth = np.asarray(depth, dtype=np.float32)
    h, w = depth.shape
    rgb = np.zeros((h, w, 3), np.uint8) if rgb is None else rgb
    return Frame(3, 0.5, rgb, depth, np.eye(4), Intrinsics(500.0, 500.0, 1.5, 0.5), "test")


class WireTest(unittest.TestCase):
    def test_data_header_is_the_documented_layout(self):
        self.assertEqual(
            wire.encode_data(2, 7, b"xy"),
            b"C3DT\x02\x01" + bytes([2, 0, 0, 0, 0, 0, 0, 0, 7, 0, 0, 0, 0, 0, 0, 0]) + b"xy",
        )
        data = wire.decode_frame(wire.encode_data(2, 7, b"xy"))
        self.assertEqual((data.index, data.seq, bytes(data.payload)), (2, 7, b"xy"))
        self.assertEqual(wire.decode_frame(wire.encode_end(5)), wire.End(5))
        self.assertEqual(wire.encode_credit(9, 4), b"C3DT\x02\x03" + struct.pack("<QQ", 9, 4))
        self.assertEqual(wire.decode_credit(wire.encode_credit(9, 4)), wire.Credit(9, 4))
        with self.assertRaises(wire.WireError):
            wire.decode_credit(wire.encode_credit(9, 0))

    def test_bad_samples_are_errors(self):
        for bad in (b"C3DT", b"X3DT" + bytes(18), b"C3DT\x09\x01" + bytes(16), b"C3DT\x02\x2a" + bytes(16),
                    wire.encode_end(1) + b"\x00"):
            with self.assertRaises(wire.WireError):
                wire.decode_frame(bad)
        with self.assertRaises(wire.WireError):
            wire.decode_credit(wire.encode_end(1))


class MaskTest(unittest.TestCase):
    def test_bits_are_row_major_lsb_first(self):
        pixels = np.zeros((3, 5), bool)
        # Box x 1..4, y 0..2 (3x2 cells): row 0 = 1 0 1, row 1 = 0 1 1 -> bits 0,2,4,5.
        pixels[0, 1] = pixels[0, 3] = pixels[1, 2] = pixels[1, 3] = True
        mask = Mask.from_array(pixels)
        self.assertEqual(mask.bbox, (1, 0, 4, 2))
        self.assertEqual(mask.bits, bytes([0b110101]))
        self.assertEqual(mask.area, 4)
        np.testing.assert_array_equal(mask.to_array(5, 3), pixels)
        self.assertIsNone(Mask.from_array(np.zeros((2, 2), bool)))


class CodecTest(unittest.TestCase):
    def test_a_mask_set_round_trips(self):
        f = frame([[1.0, 2.0, 0.0, 4.0], [0.5, 0.25, 3.0, 1.0]])
        masks = depth_bands(f.depth_m, band_m=1.0, min_area=1)
        decoded = decode(encode(MaskSet(f, masks)), "core3d.MaskSet")
        self.assertEqual(decoded.masks, masks)
        np.testing.assert_array_equal(decoded.frame.depth_m, f.depth_m)
        self.assertEqual((decoded.frame.width, decoded.frame.height, decoded.frame.index), (4, 2, 3))

    def test_a_masks_stability_round_trips_and_may_be_absent(self):
        f = frame(np.ones((2, 4)))
        with_score = Mask((0, 0, 2, 1), bytes([0b11]), 2, 0.5, 1, 0.75)
        without = Mask((1, 0, 4, 2), bytes([0b111111]), 6, 0.25, 0)
        self.assertNotIn("stability", without.to_body())
        self.assertEqual(with_score.to_body()["stability"], 0.75)
        decoded = decode(encode(MaskSet(f, [with_score, without])), "core3d.MaskSet")
        self.assertEqual([m.stability for m in decoded.masks], [0.75, None])
        self.assertEqual(decoded.masks, [with_score, without])
        body = with_score.to_body()
        body["stability"] = "high"
        with self.assertRaisesRegex(CodecError, "field `stability` has the wrong type"):
            Mask.from_body(body, 4, 2)

    def test_envelope_and_sizes_are_checked(self):
        f = frame(np.ones((2, 2)))
        data = encode(f)
        with self.assertRaisesRegex(CodecError, "expected a `core3d.MaskSet` message, found `core3d.Frame`"):
            decode(data, "core3d.MaskSet")
        envelope = msgpack.unpackb(data)
        envelope["version"] = 9
        with self.assertRaisesRegex(CodecError, "version 9 is not supported"):
            decode(msgpack.packb(envelope), "core3d.Frame")
        envelope = msgpack.unpackb(data)
        # A frame that claims 100000 x 100000 pixels with 4 bytes of depth: an error, not an allocation.
        envelope["body"]["width"] = envelope["body"]["height"] = 100000
        with self.assertRaisesRegex(CodecError, "rgb has 12 bytes, expected 30000000000"):
            decode(msgpack.packb(envelope), "core3d.Frame")
        with self.assertRaises(CodecError):
            decode(b"\xc1garbage", "core3d.Frame")
        for cut in range(0, len(data), 7):
            with self.assertRaises(CodecError):
                decode(data[:cut], "core3d.Frame")


class DepthBandsTest(unittest.TestCase):
    def test_bands_by_hand(self):
        # The case of the Rust operator's test: 0.2, 0.4 -> band 0; 0.7, 0.9, 0.5 -> 1; 1.2 -> 2.
        depth = np.array([[0.2, 0.7, 0.4, 0.0], [1.2, 0.9, np.nan, 0.5]], np.float32)
        masks = depth_bands(depth, band_m=0.5, min_area=1)
        self.assertEqual([m.area for m in masks], [2, 3, 1])
        self.assertEqual(masks[0].bbox, (0, 0, 3, 1))
        self.assertEqual([m.area for m in depth_bands(depth, band_m=0.5, near_m=0.5, far_m=1.0, min_area=1)], [3])
        self.assertEqual([m.area for m in depth_bands(depth, band_m=0.5, min_area=3)], [3])


if __name__ == "__main__":
    unittest.main()
