"""What an external node exchanges with the rest of a placed graph, read from the graph file:
its machine, the streams into and out of it and their key expressions (docs/distributed.md,
"Key expressions"), and the credit window (the graph's ``channel_capacity``)."""

import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import yaml

KIND = "external/process"
# Its name before 0.2, still accepted (core3d warns about it).
FORMER_KINDS = ("external",)
DEFAULT_CHANNEL_CAPACITY = 4


class GraphError(ValueError):
    """The graph file does not describe a runnable external node."""


def data_key(graph: str, node: str, port: str, machine: str) -> str:
    return f"core3d/{graph}/data/{node}/{port}/{machine}"


def credit_key(graph: str, node: str, port: str, machine: str) -> str:
    return f"core3d/{graph}/credit/{node}/{port}/{machine}"


def alive_key(graph: str, machine: str) -> str:
    return f"core3d/{graph}/alive/{machine}"


def status_key(graph: str, machine: str) -> str:
    return f"core3d/{graph}/status/{machine}"


@dataclass
class InputStream:
    """Output ``port`` of ``node`` on machine ``producer``, feeding the local ``ports``."""

    node: str
    port: str
    producer: str
    ports: List[str]
    data: str
    credit: str


@dataclass
class OutputStream:
    """Output ``port`` of the external node as consumed on machine ``consumer``."""

    port: str
    consumer: str
    data: str
    credit: str


@dataclass
class Plan:
    file: str
    graph: str
    node: str
    machine: str
    window: int
    inputs: Dict[str, str]
    outputs: Dict[str, str]
    config: dict
    streams_in: List[InputStream] = field(default_factory=list)
    streams_out: List[OutputStream] = field(default_factory=list)

    @property
    def neighbours(self) -> List[str]:
        names = {s.producer for s in self.streams_in} | {s.consumer for s in self.streams_out}
        names.discard(self.machine)
        return sorted(names)


def _type_map(value, what: str) -> Dict[str, str]:
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in value.items()):
        raise GraphError(f"{what} must map port names to message type names")
    return dict(value)


def plan(path: str, node_id: str, capacity: Optional[int] = None) -> Plan:
    """The plan of external node ``node_id`` in graph file ``path``. ``capacity`` is the credit
    window this node announces on its input streams (default: the graph's ``channel_capacity``);
    its senders obey the window each receiver announces."""
    try:
        with open(path, encoding="utf-8") as handle:
            spec = yaml.safe_load(handle)
    except (OSError, yaml.YAMLError) as error:
        raise GraphError(f"{path}: {error}") from None
    if not isinstance(spec, dict) or not isinstance(spec.get("nodes"), list):
        raise GraphError(f"{path}: not a core3d graph (no `nodes:` list)")
    graph = spec.get("name") or os.path.splitext(os.path.basename(path))[0]
    nodes = {n.get("id"): n for n in spec["nodes"] if isinstance(n, dict)}
    node = nodes.get(node_id)
    if node is None:
        raise GraphError(f"{path}: no node `{node_id}`; its nodes: {', '.join(map(str, nodes))}")
    if node.get("operator") != KIND and node.get("operator") not in FORMER_KINDS:
        raise GraphError(f"{path}: node `{node_id}` is `{node.get('operator')}`, not `operator: {KIND}`")
    machine = node.get("machine")
    if not isinstance(machine, str):
        raise GraphError(f"{path}: node `{node_id}` has no `machine:`")
    params = node.get("params") or {}
    window = capacity if capacity is not None else spec.get("channel_capacity", DEFAULT_CHANNEL_CAPACITY)
    result = Plan(
        file=path,
        graph=graph,
        node=node_id,
        machine=machine,
        window=max(int(window), 1),
        inputs=_type_map(params.get("inputs"), f"{path}: node `{node_id}` params.inputs"),
        outputs=_type_map(params.get("outputs"), f"{path}: node `{node_id}` params.outputs"),
        config=params.get("config") or {},
    )
    # One stream per producing port and consuming machine, fanned out to local ports.
    by_source: Dict[str, InputStream] = {}
    for port, source in sorted((node.get("inputs") or {}).items()):
        if not isinstance(source, str) or source.count("/") != 1:
            raise GraphError(f"{path}: node `{node_id}` input `{port}` must be written `node/output`")
        producer_id, producer_port = source.split("/")
        producer = nodes.get(producer_id)
        if producer is None or not isinstance(producer.get("machine"), str):
            raise GraphError(f"{path}: input `{port}` of `{node_id}` comes from `{producer_id}`, which is not placed on one machine")
        stream = by_source.get(source)
        if stream is None:
            stream = InputStream(
                producer_id,
                producer_port,
                producer["machine"],
                [],
                data_key(graph, producer_id, producer_port, machine),
                credit_key(graph, producer_id, producer_port, machine),
            )
            by_source[source] = stream
            result.streams_in.append(stream)
        stream.ports.append(port)
    for port in sorted(result.outputs):
        consumers = set()
        for other in spec["nodes"]:
            wired = (other.get("inputs") or {}).values() if isinstance(other, dict) else ()
            if f"{node_id}/{port}" in wired:
                if not isinstance(other.get("machine"), str):
                    raise GraphError(f"{path}: `{other.get('id')}` reads `{node_id}/{port}` but is not placed on one machine")
                consumers.add(other["machine"])
        for consumer in sorted(consumers):
            result.streams_out.append(
                OutputStream(
                    port,
                    consumer,
                    data_key(graph, node_id, port, consumer),
                    credit_key(graph, node_id, port, consumer),
                )
            )
    return result
