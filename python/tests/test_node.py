"""Runner._loop without a network: in-memory receivers, senders and peers, so that the seq of
finish() outputs and the handling of a malformed message body are checked exactly."""

import queue
import unittest

import msgpack
import numpy as np

from core3d_operator import Frame, Intrinsics, RawMessage, encode, wire
from core3d_operator import node as node_module
from core3d_operator.graph import Plan



class FakeStream:
    def __init__(self):
        self.data = "core3d/g/data/src/frames/py"
        self.producer = "a"
        self.ports = ["frames"]


class FakeReceiver(node_module._Receiver):
    def __init__(self):  # no session: only the counting of _Receiver
        self.stream, self.window = FakeStream(), 4
        self.consumed, self.ended, self.last_credit = 0, False, None
        self.credits = []

    def publish_credit(self):
        self.credits.append(self.consumed)


class FakeSender:
    def __init__(self):
        self.sent, self.finished = [], False

    def send(self, seq, payload):
        self.sent.append((seq, payload))

    def finish(self):
        self.finished = True


class FakePeers:
    first_failure = None

    def check(self, machine):
        pass

    def stopping(self):
        return False


def frame_bytes(index: int) -> bytes:
    depth = np.ones((2, 3), np.float32)
    frame = Frame(index, 0.0, np.zeros((2, 3, 3), np.uint8), depth, np.eye(4), Intrinsics(1.0, 1.0, 1.0, 1.0))
    return encode(frame)


def runner(process, finish=None):
    the_node = node_module.Node({"frames": "core3d.Frame"}, {"out": "demo.Count"}, process, finish)
    plan = Plan("g.yaml", "g", "relay", "py", 4, dict(the_node.inputs), dict(the_node.outputs), {})
    run = node_module.Runner(the_node, plan, config=None)
    run.receivers, run.inbound = [FakeReceiver()], queue.Queue()
    run.peers, run.senders = FakePeers(), {"out": [FakeSender()]}
    run.statuses = []
    run._status = lambda state, **fields: run.statuses.append((state, fields))
    return run


def count(value: int) -> RawMessage:
    return RawMessage("demo.Count", 1, {"n": value})


class FinishSeqTest(unittest.TestCase):
    def test_finish_outputs_carry_the_seq_after_the_last_input(self):
        seen = []

        def process(frame, context):
            seen.append(context.seq)

        def finish(context):
            seen.append(("finish", context.seq))
            return count(len(seen))

        run = runner(process, finish)
        for index, seq in enumerate((4, 5, 6)):
            run.inbound.put((0, wire.encode_data(index, seq, frame_bytes(seq))))
        run.inbound.put((0, wire.encode_end(3)))
        run._loop()
        self.assertEqual(seen, [4, 5, 6, ("finish", 7)])
        sender = run.senders["out"][0]
        self.assertEqual([seq for seq, _ in sender.sent], [7])
        self.assertTrue(sender.finished)

    def test_finish_after_no_input_is_seq_0(self):
        run = runner(lambda frame, context: None, lambda context: count(context.seq))
        run.inbound.put((0, wire.encode_end(0)))
        run._loop()
        self.assertEqual([seq for seq, _ in run.senders["out"][0].sent], [0])


def malformed_frame() -> bytes:
    body = msgpack.unpackb(frame_bytes(0), raw=False)
    # The right container (a list of 16) with contents numpy cannot convert.
    body["body"]["camera_to_world"] = [[1.0, 2.0]] * 16
    return msgpack.packb(body, use_bin_type=True)


class InboundQueueTest(unittest.TestCase):
    def test_the_inbound_queue_holds_each_stream_s_window_plus_two(self):
        self.assertEqual(node_module.inbound_capacity(1, 4), 6)
        self.assertEqual(node_module.inbound_capacity(3, 1), 9)
        # Never 0 (which queue.Queue takes as unbounded).
        self.assertEqual(node_module.inbound_capacity(0, 4), 1)


class MalformedBodyTest(unittest.TestCase):
    def test_a_malformed_body_is_a_bad_message_naming_the_key_and_the_machine(self):
        calls = []
        run = runner(lambda frame, context: calls.append(frame))
        run.inbound.put((0, wire.encode_data(0, 9, malformed_frame())))
        with self.assertRaises(node_module.RunError) as caught:
            run._loop()
        text = str(caught.exception)
        self.assertIn("`core3d/g/data/src/frames/py` from machine `a`", text)
        self.assertIn("frame 9", text)
        self.assertIn("core3d.Frame", text)
        self.assertEqual(calls, [])
        self.assertNotIsInstance(caught.exception, node_module.Interrupted)


if __name__ == "__main__":
    unittest.main()
