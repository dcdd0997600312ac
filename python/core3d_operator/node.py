"""Running a Python function as a node of a distributed core3d graph.

The process joins the graph's Zenoh peers as the machine its node is placed on and speaks the
protocol of docs/distributed.md exactly as a core3d process does:

- a liveliness token ``core3d/<graph>/alive/<machine>``, and a watch on the others' tokens: a
  neighbour whose token disappears before it said ``finished`` ends the run (exit 1);
- JSON status on ``core3d/<graph>/status/<machine>`` (failed / stopped / finished), and a watch
  on the others': a failure or stop anywhere stops this node too;
- per input stream, the consumer's credit (``consumed``, a running count, and this node's
  ``window``), published after each message is handed on and repeated every 200 ms while waiting; ``index`` and end ``count``
  checked, so nothing is lost or reordered silently;
- per output stream, the producer's rule: sample ``n`` (data or end) is put only once
  ``n < consumed + window`` (the window the receiver announced), with ``Block`` congestion control; at the end an end sample, and
  the node finishes only when the consumer has taken it.
"""

import argparse
import json
import queue
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Dict, List, Optional

import zenoh

from . import codec, wire
from .graph import GraphError, Plan, alive_key, plan, status_key

CREDIT_REFRESH = 0.2
POLL = 0.05


class RunError(Exception):
    """A run that cannot go on; the message is what the process prints after ``error: ``."""


class Stopped(Exception):
    """Another machine failed or stopped: this node stops without failing itself."""


class Interrupted(RunError):
    """This process got Ctrl-C (SIGINT): it told the others (``interrupted: true``); exit 130."""


@dataclass
class Context:
    """What the process function gets besides the message."""

    port: str
    seq: int
    node: str
    machine: str
    config: dict


@dataclass
class Node:
    """A Python operator: its ports' message types and its functions.

    ``process(message, context)`` is called for every input message in arrival order and
    returns ``None`` (nothing), a message (when the node has exactly one output port), or a
    dict from output port to a message or a list of messages. ``finish(context)`` (optional) is
    called once at the end of the stream and returns the same.
    """

    inputs: Dict[str, str]
    outputs: Dict[str, str]
    process: Callable
    finish: Optional[Callable] = None


def operator(inputs: Dict[str, str], outputs: Dict[str, str], finish: Optional[Callable] = None):
    """Decorator: ``@operator(inputs={"frames": "core3d.Frame"}, outputs={"masks": "core3d.MaskSet"})``."""

    def wrap(function: Callable) -> Node:
        return Node(dict(inputs), dict(outputs), function, finish)

    return wrap


# core3d's defaults, as (Zenoh key, JSON5 value); the same as the Rust transport's.
_DEFAULTS = (
    ("mode", '"peer"'),
    ("scouting/multicast/enabled", "false"),
    ("scouting/gossip/enabled", "false"),
    # Zenoh's default peer listener is every interface: listen only where told.
    ("listen/endpoints", "[]"),
    ("connect/retry", "{period_init_ms: 100, period_max_ms: 1000, period_increase_factor: 2}"),
)


def zenoh_config(listen, connect, config_file=None) -> "zenoh.Config":
    """core3d's default: peer mode, no multicast or gossip scouting, listen only where told.

    A config file overrides only the keys it sets: a key whose value in the file is still
    Zenoh's built-in default (e.g. no ``listen`` given) gets core3d's default instead."""
    config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    zenoh_default = zenoh.Config()
    for key, value in _DEFAULTS:
        if config.get_json(key) == zenoh_default.get_json(key):
            config.insert_json5(key, value)
    if listen:
        config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    if connect:
        config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    return config


class _Peers:
    """Who is alive, who lost its token before finishing, and what each machine reported."""

    def __init__(self, graph: str, own: str):
        self.graph, self.own = graph, own
        self.lock = threading.Condition()
        self.alive, self.lost, self.status = set(), set(), {}
        self.first_failure = None

    def on_liveliness(self, sample):
        machine = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self.alive.add(machine)
            else:
                self.alive.discard(machine)
                if self.status.get(machine, {}).get("state") != "finished":
                    self.lost.add(machine)
            self.lock.notify_all()

    def on_status(self, sample):
        machine = str(sample.key_expr).rsplit("/", 1)[-1]
        if machine == self.own:
            return
        try:
            status = json.loads(sample.payload.to_bytes())
        except ValueError:
            return
        if not isinstance(status, dict):
            return
        with self.lock:
            self.status[machine] = status
            if status.get("state") == "failed" and self.first_failure is None:
                self.first_failure = status
            self.lock.notify_all()

    def check(self, machine: str):
        with self.lock:
            if machine in self.lost:
                raise RunError(
                    f"lost machine `{machine}`: its liveliness token `{alive_key(self.graph, machine)}` "
                    "disappeared (the process was killed or the network is down)"
                )

    def stopping(self) -> bool:
        with self.lock:
            return any(s.get("state") in ("failed", "stopped") for s in self.status.values())

    def interrupted_machine(self) -> Optional[str]:
        with self.lock:
            for machine, status in self.status.items():
                if status.get("state") == "stopped" and status.get("interrupted") is True:
                    return machine
        return None

    def stopping_machine(self, machine: str) -> bool:
        with self.lock:
            return self.status.get(machine, {}).get("state") in ("failed", "stopped")

    def wait_for(self, machines: List[str], timeout: float):
        deadline = time.monotonic() + timeout
        with self.lock:
            while True:
                missing = [m for m in machines if m not in self.alive and m not in self.lost]
                if not missing:
                    return
                left = deadline - time.monotonic()
                if left <= 0:
                    raise RunError(
                        f"gave up after {timeout:g}s (--peer-timeout) waiting for machine `{missing[0]}`: "
                        f"no liveliness token `{alive_key(self.graph, missing[0])}` appeared "
                        "(is its process running, and do --listen/--connect let the two reach each other?)"
                    )
                self.lock.wait(min(left, 0.1))


class _Sender:
    """The producing end of one output stream, with credit flow control."""

    def __init__(self, session, stream, peers: _Peers, timeout: float):
        self.stream, self.peers, self.timeout = stream, peers, timeout
        # The receiver's window, from its latest credit.
        self.window = 0
        self.sent = 0
        self.seen = False
        self.consumed = 0
        self.bad = None
        self.cond = threading.Condition()
        self.created = time.monotonic()
        self.publisher = session.declare_publisher(
            stream.data, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self.subscriber = session.declare_subscriber(stream.credit, self._on_credit)

    def _on_credit(self, sample):
        with self.cond:
            try:
                credit = wire.decode_credit(sample.payload.to_bytes())
                self.seen = True
                self.consumed = max(self.consumed, credit.consumed)
                self.window = credit.window
            except wire.WireError as error:
                self.bad = self.bad or f"{self.stream.credit}: {error}"
            self.cond.notify_all()

    def _wait(self, ready):
        with self.cond:
            while True:
                if self.bad:
                    raise RunError(f"bad sample from machine `{self.stream.consumer}`: {self.bad}")
                if self.seen and ready():
                    return
                self.peers.check(self.stream.consumer)
                if self.peers.stopping_machine(self.stream.consumer):
                    raise Stopped()
                if not self.seen and time.monotonic() - self.created > self.timeout:
                    raise RunError(
                        f"gave up after {self.timeout:g}s (--peer-timeout) waiting for machine "
                        f"`{self.stream.consumer}`: nothing subscribed to `{self.stream.data}`"
                    )
                self.cond.wait(POLL)

    def _put(self, payload: bytes):
        self._wait(lambda: self.sent < self.consumed + self.window)
        self.publisher.put(payload)
        self.sent += 1

    def send(self, seq: int, payload: bytes):
        self._put(wire.encode_data(self.sent, seq, payload))

    def finish(self):
        count = self.sent
        self._put(wire.encode_end(count))
        self._wait(lambda: self.consumed >= count + 1)


class _Receiver:
    """The consuming end of one input stream; samples go to the node's single inbound queue."""

    def __init__(self, session, stream, number: int, inbound: "queue.Queue", window: int):
        self.stream, self.window = stream, window
        self.consumed = 0
        self.ended = False
        self.last_credit = None
        self.credit = session.declare_publisher(
            stream.credit, congestion_control=zenoh.CongestionControl.BLOCK
        )
        self.subscriber = session.declare_subscriber(
            stream.data, lambda sample: inbound.put((number, sample.payload.to_bytes()))
        )

    def publish_credit(self):
        self.credit.put(wire.encode_credit(self.consumed, self.window))
        self.last_credit = time.monotonic()

    def refresh(self):
        if self.last_credit is None or time.monotonic() - self.last_credit >= CREDIT_REFRESH:
            self.publish_credit()

    def bad(self, message: str) -> RunError:
        return RunError(f"`{self.stream.data}` from machine `{self.stream.producer}`: {message}")


def inbound_capacity(streams: int, window: int) -> int:
    """The node's inbound queue: each stream's window plus 2, as a Rust receiver's FIFO.

    Credit keeps a well-behaved producer to ``window`` samples in flight, so the queue never
    fills; a producer that ignores credit fills it, and then Zenoh's delivery thread waits on
    it (the link stalls) instead of this process buffering without bound."""
    return max(1, streams * (max(1, window) + 2))


def _outputs(node: Node, result) -> List[tuple]:
    """(port, message) pairs of what a function returned."""
    if result is None:
        return []
    if not isinstance(result, dict):
        if len(node.outputs) != 1:
            raise TypeError(
                f"returned a bare message, but the node has {len(node.outputs)} output ports: return {{port: message}}"
            )
        result = {next(iter(node.outputs)): result}
    pairs = []
    for port, messages in result.items():
        if port not in node.outputs:
            raise TypeError(f"returned a message for `{port}`, which is not an output port ({', '.join(node.outputs)})")
        for message in messages if isinstance(messages, list) else [messages]:
            found = codec.type_name(message)
            if found != node.outputs[port]:
                raise TypeError(f"output `{port}` takes `{node.outputs[port]}`, but a `{found}` was returned")
            pairs.append((port, message))
    return pairs


class Runner:
    """One run of ``node`` as node ``plan.node`` of a distributed graph."""

    def __init__(self, node: Node, plan: Plan, config: "zenoh.Config", peer_timeout: float = 30.0):
        if plan.inputs != node.inputs or plan.outputs != node.outputs:
            raise GraphError(
                f"{plan.file}: node `{plan.node}` declares inputs {plan.inputs} and outputs {plan.outputs}, "
                f"but the Python operator takes inputs {node.inputs} and outputs {node.outputs}"
            )
        self.node, self.plan, self.config, self.timeout = node, plan, config, peer_timeout

    def _status(self, state: str, **fields):
        self.status.put(json.dumps({"state": state, "machine": self.plan.machine, **fields}))

    def _emit(self, pairs, seq: int):
        for port, message in pairs:
            payload = codec.encode(message)
            for sender in self.senders[port]:
                sender.send(seq, payload)

    def _call(self, function, seq, *args):
        try:
            return _outputs(self.node, function(*args))
        except (Stopped, RunError):
            raise
        except Exception as error:
            message = f"{type(error).__name__}: {error}"
            self._status(
                "failed",
                node=self.plan.node,
                kind="external/process",
                frame=seq,
                message=message,
            )
            where = "at end of stream" if seq is None else f"at frame {seq}"
            raise RunError(
                f"node `{self.plan.node}` (external/process) on machine `{self.plan.machine}` failed {where}: {message}"
            ) from error

    def _remote_failure(self) -> Optional[RunError]:
        failure = self.peers.first_failure
        if failure is None:
            return None
        frame = failure.get("frame")
        where = "at end of stream" if frame is None else f"at frame {frame}"
        return RunError(
            f"node `{failure.get('node')}` ({failure.get('kind')}) on machine `{failure.get('machine')}` "
            f"failed {where}: {failure.get('message')}"
        )

    def _loop(self):
        types = self.node.inputs
        # The seq of the last input message: what finish() emits carries the one after it, as
        # a built-in node's end-of-stream output does (the merger's map: the frame count).
        last_seq = None
        while not all(r.ended for r in self.receivers):
            for receiver in self.receivers:
                if not receiver.ended:
                    receiver.refresh()
            try:
                number, data = self.inbound.get(timeout=POLL)
            except queue.Empty:
                for receiver in self.receivers:
                    if not receiver.ended:
                        self.peers.check(receiver.stream.producer)
                if self.peers.stopping():
                    raise Stopped()
                continue
            receiver = self.receivers[number]
            try:
                frame = wire.decode_frame(data)
            except wire.WireError as error:
                raise receiver.bad(str(error)) from None
            if isinstance(frame, wire.End):
                if frame.count != receiver.consumed:
                    raise receiver.bad(f"the stream ended after {frame.count} messages, but {receiver.consumed} arrived")
                receiver.consumed += 1
                receiver.ended = True
                receiver.publish_credit()
                continue
            if frame.index != receiver.consumed:
                raise receiver.bad(f"message #{frame.index} arrived where #{receiver.consumed} was due (lost or reordered)")
            for port in receiver.stream.ports:
                try:
                    message = codec.decode(bytes(frame.payload), types[port])
                except codec.CodecError as error:
                    raise receiver.bad(f"frame {frame.seq}: {error}") from None
                context = Context(port, frame.seq, self.plan.node, self.plan.machine, self.plan.config)
                self._emit(self._call(self.node.process, frame.seq, message, context), frame.seq)
            last_seq = frame.seq if last_seq is None else max(last_seq, frame.seq)
            receiver.consumed += 1
            receiver.publish_credit()
        if self.node.finish is not None:
            end_seq = 0 if last_seq is None else last_seq + 1
            context = Context("", end_seq, self.plan.node, self.plan.machine, self.plan.config)
            self._emit(self._call(self.node.finish, None, context), end_seq)
        for senders in self.senders.values():
            for sender in senders:
                sender.finish()

    def run(self) -> None:
        """Runs to the end of the stream; raises :class:`RunError` when the run fails."""
        plan = self.plan
        session = zenoh.open(self.config)
        try:
            self.peers = _Peers(plan.graph, plan.machine)
            self._liveliness = session.liveliness().declare_subscriber(
                f"core3d/{plan.graph}/alive/*", self.peers.on_liveliness, history=True
            )
            self._status_subscriber = session.declare_subscriber(
                f"core3d/{plan.graph}/status/*", self.peers.on_status
            )
            self.status = session.declare_publisher(
                status_key(plan.graph, plan.machine), congestion_control=zenoh.CongestionControl.BLOCK
            )
            self.inbound = queue.Queue(maxsize=inbound_capacity(len(plan.streams_in), plan.window))
            self.receivers = [
                _Receiver(session, stream, number, self.inbound, plan.window) for number, stream in enumerate(plan.streams_in)
            ]
            self.senders = {port: [] for port in plan.outputs}
            for stream in plan.streams_out:
                self.senders[stream.port].append(_Sender(session, stream, self.peers, self.timeout))
            self._token = session.liveliness().declare_token(alive_key(plan.graph, plan.machine))
            try:
                self.peers.wait_for(plan.neighbours, self.timeout)
                self._loop()
            except Stopped:
                self._status("stopped")
                failure = self._remote_failure()
                if failure is not None:
                    raise failure from None
                interrupted = self.peers.interrupted_machine()
                if interrupted is not None:
                    raise RunError(
                        f"machine `{interrupted}` was interrupted (Ctrl-C) before this machine's streams "
                        "were taken to the end; this machine stopped too"
                    ) from None
                raise RunError("stopped: another machine stopped the run") from None
            except KeyboardInterrupt:
                self._status("stopped", interrupted=True)
                raise Interrupted(
                    f"interrupted (Ctrl-C): machine `{plan.machine}` stopped and told the others"
                ) from None
            except RunError:
                failure = self._remote_failure()
                if failure is not None:
                    raise failure from None
                raise
            self._status("finished")
        finally:
            # Let queued samples (status, credits) leave before the link closes.
            time.sleep(0.05)
            session.close()


def run(
    node: Node,
    graph: str,
    node_id: str,
    listen=(),
    connect=(),
    zenoh_config_file: Optional[str] = None,
    peer_timeout: float = 30.0,
    capacity: Optional[int] = None,
) -> None:
    """Runs ``node`` as node ``node_id`` of graph file ``graph``; raises :class:`RunError`."""
    the_plan = plan(graph, node_id, capacity)
    Runner(node, the_plan, zenoh_config(listen, connect, zenoh_config_file), peer_timeout).run()


MAX_PEER_TIMEOUT_S = 7 * 24 * 3600.0


def peer_timeout_seconds(text: str) -> float:
    """``--peer-timeout``: a finite number of seconds from 0 to a week (as ``core3d run``)."""
    try:
        seconds = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"`{text}` is not a number of seconds") from None
    if not 0.0 <= seconds <= MAX_PEER_TIMEOUT_S:  # also false for NaN
        raise argparse.ArgumentTypeError(
            f"`{text}` is out of range: give a finite number of seconds from 0 to {MAX_PEER_TIMEOUT_S:g} (a week)"
        )
    return seconds


def main(node: Node, argv=None, description: Optional[str] = None) -> None:
    """Command line of an operator script: ``--graph FILE --node ID`` and the network options of
    ``core3d run`` (``--listen``, ``--connect``, ``--zenoh-config``, ``--peer-timeout``,
    ``--capacity``). Exits 0 at the end of the stream, 1 on failure, 2 on a bad graph."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--graph", required=True, help="the graph file (the same as the core3d processes run)")
    parser.add_argument("--node", required=True, help="the id of this external node in the graph")
    parser.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                        help="listen for other machines here, e.g. tcp/127.0.0.1:7447 (repeatable; default: nowhere)")
    parser.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                        help="connect to another machine's endpoint (repeatable)")
    parser.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 config (TLS, auth, ACL)")
    parser.add_argument("--peer-timeout", type=peer_timeout_seconds, default=30.0, metavar="SECONDS",
                        help="how long to wait for a machine that has not appeared (default 30)")
    parser.add_argument("--capacity", type=int, metavar="N",
                        help="the credit window this node announces on its inputs (default: the graph's channel_capacity)")
    args = parser.parse_args(argv)
    # Zenoh's own log: warnings and errors only, unless RUST_LOG says otherwise.
    zenoh.init_log_from_env_or("error")
    try:
        run(node, args.graph, args.node, args.listen, args.connect, args.zenoh_config,
            args.peer_timeout, args.capacity)
    except GraphError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(2)
    except Interrupted as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(130)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        # Ctrl-C before the session was open or while it closed: nothing to tell the others.
        print("error: interrupted (Ctrl-C)", file=sys.stderr)
        sys.exit(130)
