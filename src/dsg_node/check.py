"""Checks of a scene-graph file before any node uses it (`source:=file:PATH`).

spark_dsg reads some broken graphs without complaint: a node without a position is put at
the origin, edges to nodes of layers we skip are dropped, a graph of unknown layers is
empty. The observation then fails (or, worse, runs) much later, in another process. So
a file is checked once, up front, and every problem is one line naming the file:
unreadable or not a spark_dsg graph (JSON nested too deeply for the parser included), a
node id given twice, NaN or missing positions, edges to missing nodes, no places, only
layers the observation does not use.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from dsg_node.dsg import KEPT_LAYERS, SceneGraph
from dsg_node.labels import LabelMap
from dsgnav.layers import PLACES


class GraphFileError(ValueError):
    """A scene-graph file that cannot be observed (one line naming the file and why)."""


def node_symbol(node_id: object) -> str:
    """A spark_dsg node id as spark_dsg prints it (`p(6)`: the key character in the top
    byte, the index below), beside the raw number that a JSON file holds."""
    if isinstance(node_id, int) and not isinstance(node_id, bool) and 0 <= node_id < 2**64:
        key, index = node_id >> 56, node_id & (2**56 - 1)
        if 32 < key < 127:
            return f"{node_id} ({chr(key)}({index}))"
    return repr(node_id)


def _check_json(path: Path, data: object) -> None:
    """What spark_dsg's JSON reader would accept silently or reject with a parser trace."""
    if not isinstance(data, dict) or not isinstance(data.get("nodes"), list):
        raise GraphFileError(f"{path}: not a spark_dsg graph (no 'nodes' list)")
    ids: dict[object, int] = {}
    for i, node in enumerate(data["nodes"]):
        if not isinstance(node, dict) or "id" not in node:
            raise GraphFileError(f"{path}: node {i} has no id")
        try:
            first = ids.setdefault(node["id"], i)
        except TypeError:  # an unhashable id (a list, a mapping)
            raise GraphFileError(f"{path}: node {i} has an id that is not a number") from None
        if first != i:  # spark_dsg: "failed to add p(6)", naming neither file nor cause
            raise GraphFileError(
                f"{path}: node id {node_symbol(node['id'])} appears twice (nodes {first} "
                f"and {i}); every node needs its own id"
            )
        pos = (node.get("attributes") or {}).get("position")
        if not isinstance(pos, list) or len(pos) != 3:
            raise GraphFileError(f"{path}: node {node['id']} has no position")
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in pos):
            raise GraphFileError(f"{path}: node {node['id']} has a non-finite position {pos}")
    for edge in data.get("edges") or []:
        for end in ("source", "target"):
            if isinstance(edge, dict) and edge.get(end) not in ids:
                raise GraphFileError(
                    f"{path}: an edge {edge.get('source')} -> {edge.get('target')} names a "
                    f"node that is not in the graph ({edge.get(end)})"
                )
    layers = {node.get("layer") for node in data["nodes"]}
    if data["nodes"] and not layers & set(KEPT_LAYERS):
        raise GraphFileError(
            f"{path}: only layers {sorted(map(str, layers))}, none the observation uses "
            f"(objects 2, places 3, rooms 4, buildings 5)"
        )


def check_graph(graph: SceneGraph, path: str | Path) -> SceneGraph:
    """The checks every graph must pass, however it was read (JSON or binary)."""
    if graph.num_nodes == 0:
        raise GraphFileError(f"{path}: no nodes in the layers the observation uses (2..5)")
    if not np.isfinite(graph.position).all():
        bad = int(np.flatnonzero(~np.isfinite(graph.position).all(axis=1))[0])
        raise GraphFileError(f"{path}: node {int(graph.ids[bad])} has a non-finite position")
    if not (graph.layer == PLACES).any():
        raise GraphFileError(f"{path}: no places (layer 3): no free space to move in")
    return graph


def load_graph_file(path: str | Path, label_map: LabelMap | None = None) -> SceneGraph:
    """Read and check a spark_dsg file (.json or binary); GraphFileError for any problem."""
    p = Path(path)
    if not p.is_file():
        raise GraphFileError(f"{p}: no such scene graph file")
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise GraphFileError(f"{p}: unreadable ({e.strerror})") from e
    if p.suffix.lower() == ".json" or raw[:1] in (b"{", b"["):
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as e:
            raise GraphFileError(f"{p}: not a JSON scene graph ({type(e).__name__})") from e
        except RecursionError:  # python's parser recurses once per [ or {
            raise GraphFileError(
                f"{p}: not a JSON scene graph (nested too deeply to parse; a spark_dsg "
                "graph is a few levels deep)"
            ) from None
        _check_json(p, data)
    try:
        graph = SceneGraph.load(p, label_map)
    except Exception as e:  # noqa: BLE001 - spark_dsg raises RuntimeError with parser traces
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise GraphFileError(f"{p}: not a readable spark_dsg graph ({first[:160]})") from e
    return check_graph(graph, p)


__all__ = ["GraphFileError", "check_graph", "load_graph_file", "node_symbol"]
