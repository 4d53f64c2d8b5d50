"""A coverage walk over the place graph: a pose sequence that keeps entering new rooms.

Used by the reveal benchmark and figure (and tests) as a stand-in trajectory that exercises
the incremental DSG the way an exploring policy does, rather than a random walk that
stays in one room: from the current place, walk the place graph (BFS shortest path) to
the nearest place of a room not entered yet, look around once on entering it (8 turns of
45 deg), and repeat; when every room was entered, go to the nearest unvisited place.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from dsg_node.dsg import SceneGraph
from dsgnav.layers import PLACES, ROOMS


def _bfs_path(adj: list[list[int]], start: int, goal_ok) -> list[int] | None:
    prev = {start: -1}
    queue = deque([start])
    while queue:
        u = queue.popleft()
        if u != start and goal_ok(u):
            path = [u]
            while prev[path[-1]] != -1:
                path.append(prev[path[-1]])
            return path[::-1]
        for v in adj[u]:
            if v not in prev:
                prev[v] = u
                queue.append(v)
    return None


def coverage_walk(
    graph: SceneGraph, steps: int = 400, seed: int = 0, step_m: float = 0.5
) -> np.ndarray:
    """float[steps, 3] poses (x, y, yaw) along the place graph, starting at a random place."""
    rng = np.random.default_rng(seed)
    places = np.flatnonzero(graph.layer == PLACES)
    if places.size == 0:
        raise ValueError("coverage_walk needs a graph with places")
    pos = {int(p): i for i, p in enumerate(places)}
    adj: list[list[int]] = [[] for _ in places]
    for a, b in graph.edges:
        if a in pos and b in pos:
            adj[pos[a]].append(pos[b])
            adj[pos[b]].append(pos[a])
    room = np.full(places.size, -1, dtype=np.int64)
    pr, ro = graph.linked(PLACES, ROOMS)
    room[[pos[int(p)] for p in pr]] = ro
    xy = graph.position[places, :2]
    cur = int(rng.integers(places.size))
    yaw = float(rng.uniform(-math.pi, math.pi))
    poses: list[tuple[float, float, float]] = []
    seen_rooms: set[int] = set()
    visited = np.zeros(places.size, dtype=bool)

    def look_around(x: float, y: float, yaw0: float) -> None:
        for k in range(1, 9):
            poses.append((x, y, yaw0 + k * math.pi / 4))

    poses.append((*xy[cur], yaw))
    while len(poses) < steps:
        visited[cur] = True
        if room[cur] >= 0 and room[cur] not in seen_rooms:
            seen_rooms.add(int(room[cur]))
            look_around(*xy[cur], poses[-1][2])
        path = _bfs_path(adj, cur, lambda u: room[u] >= 0 and room[u] not in seen_rooms)
        if path is None:
            path = _bfs_path(adj, cur, lambda u: not visited[u])
        if path is None:  # everything visited (or a disconnected piece): jump elsewhere
            visited[:] = False
            cur = int(rng.integers(places.size))
            poses.append((*xy[cur], poses[-1][2]))
            continue
        for u, v in zip(path[:-1], path[1:], strict=True):
            d = xy[v] - xy[u]
            length = float(np.hypot(*d))
            heading = math.atan2(d[1], d[0]) if length > 0 else poses[-1][2]
            n = max(1, math.ceil(length / step_m))
            for i in range(1, n + 1):
                p = xy[u] + d * (i / n)
                poses.append((float(p[0]), float(p[1]), heading))
            visited[v] = True
            if room[v] >= 0 and room[v] not in seen_rooms:
                break  # entered a new room: look around there first
        cur = v
    return np.array(poses[:steps], dtype=np.float64)
