"""The one result type of every condenser: waypoints, their hop graph, a deployment.

The graph has an edge m -> m' iff ||c_m - c_m'|| <= v_max * dt (self-loops = hover).
It is stored as a neighbour table padded to the largest degree with a mask, the
layout the environment's action space needs. Files hold tensors only
(safetensors) plus the JSON of the config that made them.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from rl_uav.atomic import atomic_write
from rl_uav.errors import ConfigError


@dataclass
class WaypointGraph:
    waypoints: torch.Tensor  # [M, 2] metres
    neighbours: torch.Tensor  # [M, D] long; padded entries repeat the node itself
    mask: torch.Tensor  # [M, D] bool, True where neighbours[m, d] is a real move
    hop_m: float
    deployment: torch.Tensor | None = None  # [N] waypoint ids of the condenser's static deployment
    diagnostics: dict[str, torch.Tensor] = field(default_factory=dict)  # traces and counts
    meta: dict = field(default_factory=dict)  # JSON-able: condenser name, config, scalars

    @property
    def num_waypoints(self) -> int:
        return self.waypoints.shape[0]

    @property
    def max_degree(self) -> int:
        return self.neighbours.shape[1]

    @property
    def num_edges(self) -> int:
        """Directed edges, self-loops included."""
        return int(self.mask.sum())

    def save(self, path: str | Path) -> None:
        """Atomic write: a crash never leaves a half-written graph file behind."""
        tensors = {"waypoints": self.waypoints, "neighbours": self.neighbours, "mask": self.mask}
        if self.deployment is not None:
            tensors["deployment"] = self.deployment
        tensors.update({f"diag.{k}": v.contiguous() for k, v in self.diagnostics.items()})
        meta = {"hop_m": json.dumps(self.hop_m), "meta": json.dumps(self.meta)}
        atomic_write(path, lambda tmp: save_file({k: v.contiguous() for k, v in tensors.items()}, tmp, metadata=meta))

    @classmethod
    def load(cls, path: str | Path) -> WaypointGraph:
        from safetensors import safe_open

        with safe_open(str(path), framework="pt") as f:
            md = f.metadata()
        t = load_file(str(path))
        diags = {k[5:]: v for k, v in t.items() if k.startswith("diag.")}
        return cls(
            t["waypoints"], t["neighbours"], t["mask"], json.loads(md["hop_m"]), t.get("deployment"), diags, json.loads(md["meta"])
        )


def adjacency(points: torch.Tensor, hop_m: float) -> torch.Tensor:
    """Boolean [M, M] hop adjacency (self-loops included)."""
    return adjacency_between(points, points, hop_m)


def adjacency_between(a: torch.Tensor, b: torch.Tensor, hop_m: float) -> torch.Tensor:
    """Boolean [A, B]: which points of ``b`` are within one hop of each point of ``a``.

    Per coordinate, so no [A, B, 2] intermediate is built (dx^2 + dy^2 is the same sum
    of the same two squares either way: the edges do not depend on how it is computed).
    """
    dx = a[:, 0:1] - b[:, 0]
    dy = a[:, 1:2] - b[:, 1]
    return dx * dx + dy * dy <= hop_m * hop_m * (1 + 1e-9)


def component_labels(adj: torch.Tensor) -> torch.Tensor:
    """Connected-component label of each node (the smallest node id in its component).

    Label propagation by repeated neighbour-min: converges in diameter-many rounds.
    The graph is undirected, so connected means strongly connected.
    """
    m = adj.shape[0]
    labels = torch.arange(m)
    big = torch.full((m, m), m, dtype=torch.long)
    while True:
        new = torch.where(adj, labels.unsqueeze(0).expand(m, m), big).amin(1)
        if torch.equal(new, labels):
            return labels
        labels = new


def num_components(points: torch.Tensor, hop_m: float) -> int:
    return int(component_labels(adjacency(points, hop_m)).unique().numel())


def hop_edges(a: torch.Tensor, b: torch.Tensor, hop_m: float, rows: int = 1024) -> tuple[np.ndarray, np.ndarray]:
    """(i, j) of every pair with ``b[j]`` within one hop of ``a[i]``: :func:`adjacency_between`
    in blocks of ``rows``, so a large pool never holds a dense [A, B] matrix."""
    ii, jj = [], []
    for start in range(0, a.shape[0], rows):
        i, j = adjacency_between(a[start:start + rows], b, hop_m).nonzero(as_tuple=True)
        ii.append(i.numpy() + start)
        jj.append(j.numpy())
    return np.concatenate(ii), np.concatenate(jj)


def connect(points: torch.Tensor, pool: torch.Tensor, hop_m: float) -> tuple[torch.Tensor, int]:
    """Add bridging points from ``pool`` until the hop graph of ``points`` is connected.

    Greedy: repeatedly join the largest component to the component nearest to it
    in hops through pool points, adding the pool points on that path. If the pool
    cannot bridge a gap, points are laid on the straight segment at hop spacing.
    Returns (points, number added).

    The hop graph of points + pool is built once, sparse, and grown by the edges of the
    points each bridge adds; components and the search run on it. Node ids here are
    fixed (first points, then the pool, then the added points); ``order`` is where a
    node stands in "points (first and added), then the pool", the order in which ties
    are broken (the lowest wins), as a dense search over that list would break them.
    """
    # imported here: SciPy is ~2 s of start-up that a run whose graph comes from the cache never needs
    from scipy import sparse
    from scipy.sparse import csgraph

    m0, p = points.shape[0], pool.shape[0]
    nodes = torch.cat([points, pool])
    i, j = hop_edges(nodes, nodes, hop_m)
    added = 0
    while True:
        n = nodes.shape[0]
        graph = sparse.csr_matrix((np.ones(i.shape[0], dtype=bool), (i, j)), shape=(n, n))
        point_ids = np.concatenate([np.arange(m0), np.arange(m0 + p, n)])  # points in their order
        order = np.empty(n, dtype=np.int64)
        order[point_ids] = np.arange(point_ids.shape[0])
        order[m0:m0 + p] = point_ids.shape[0] + np.arange(p)
        _, comp = csgraph.connected_components(graph[point_ids][:, point_ids], directed=False)
        # label = the first point of the component (as label propagation by neighbour-min gives)
        first = np.full(comp.max() + 1, point_ids.shape[0])
        np.minimum.at(first, comp, np.arange(point_ids.shape[0]))
        labels = first[comp]
        comps, counts = np.unique(labels, return_counts=True)
        if comps.shape[0] == 1:
            return points, added
        in_main = labels == comps[counts.argmax()]
        bridge = _pool_path(graph, point_ids, order, in_main, nodes)
        if bridge is None:
            main, rest = torch.from_numpy(in_main), torch.from_numpy(~in_main)
            bridge = _straight_segment(points[main], points[rest], hop_m)
        b = bridge.shape[0]
        bi, bj = hop_edges(bridge, torch.cat([nodes, bridge]), hop_m)  # the new nodes get ids n .. n + b - 1
        old = bj < n  # links to earlier nodes, mirrored; links among the new nodes are both in (bi, bj)
        i, j = np.concatenate([i, bi + n, bj[old]]), np.concatenate([j, bj, bi[old] + n])
        nodes, points = torch.cat([nodes, bridge]), torch.cat([points, bridge])
        added += b


def _pool_path(graph, point_ids: np.ndarray, order: np.ndarray, in_main: np.ndarray, nodes: torch.Tensor) -> torch.Tensor | None:
    """Pool points on a fewest-hop path from the main component to any other one.

    Breadth-first search over points + pool in which only pool nodes extend the
    search; a node's parent is its first neighbour (by ``order``) in the frontier it was
    reached from, and the path ends at the first other point reached. None when no
    other component can be reached.
    """
    n = nodes.shape[0]
    is_point = np.zeros(n, dtype=bool)
    is_point[point_ids] = True
    other = np.zeros(n, dtype=bool)
    other[point_ids[~in_main]] = True
    parent = np.full(n, -1, dtype=np.int64)
    frontier = np.zeros(n, dtype=bool)
    frontier[point_ids[in_main]] = True
    seen = frontier.copy()
    by_order = np.empty(n, dtype=np.int64)
    by_order[order] = np.arange(n)  # the node at each position of the order
    while frontier.any():
        src = np.flatnonzero(frontier)
        sub = graph[src].tocoo()  # edges out of the frontier (the graph is symmetric)
        src_of, dst = src[sub.row], sub.col
        fresh = ~seen[dst]
        src_of, dst = src_of[fresh], dst[fresh]
        if dst.shape[0] == 0:
            return None
        # per reached node, the frontier neighbour first in order
        best = np.full(n, np.iinfo(np.int64).max)
        np.minimum.at(best, dst, order[src_of])
        reach = best < np.iinfo(np.int64).max
        parent[reach] = by_order[best[reach]]
        seen |= reach
        hits = np.flatnonzero(reach & other)
        if hits.shape[0]:
            node = int(parent[hits[order[hits].argmin()]])
            path = []
            while not is_point[node]:  # walk back through pool nodes to the main component
                path.append(node)
                node = int(parent[node])
            return nodes[path]
        frontier = reach
    return None


def _straight_segment(main: torch.Tensor, rest: torch.Tensor, hop_m: float) -> torch.Tensor:
    """Points at hop spacing between the closest pair of a main and another point."""
    d = torch.cdist(main, rest)
    i, j = divmod(int(d.argmin()), d.shape[1])
    a, b = main[i], rest[j]
    steps = int(torch.ceil(torch.dist(a, b) / (hop_m * 0.999)))
    return a + (torch.arange(1, steps).unsqueeze(1) / steps) * (b - a)


def neighbour_table(points: torch.Tensor, hop_m: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Neighbours of every waypoint, padded to the largest degree: ([M, D] ids, [M, D] mask).

    Each row lists the node itself first (hover), then the others by id; padding
    repeats the node itself and is masked out.
    """
    adj = adjacency(points, hop_m)
    m = points.shape[0]
    deg = adj.sum(1)
    d = int(deg.max())
    ids = torch.arange(m)
    # sort key: self first, then neighbours by id, then non-neighbours
    key = torch.where(adj, ids.unsqueeze(0).expand(m, m), m + ids.unsqueeze(0).expand(m, m))
    key[ids, ids] = -1
    order = key.argsort(1)[:, :d]
    mask = torch.arange(d).unsqueeze(0) < deg.unsqueeze(1)
    neighbours = torch.where(mask, order, ids.unsqueeze(1))
    return neighbours, mask


def fewest_hops(neighbours: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Fewest hops between every pair of waypoints ``[M, M]`` of the neighbour table ``neighbours`` [M, D]
    (real moves where ``mask``), breadth-first from all sources at once."""
    m = neighbours.shape[0]
    adj = torch.zeros(m, m, dtype=torch.bool)
    adj[torch.arange(m).unsqueeze(1).expand_as(neighbours)[mask], neighbours[mask]] = True
    dist = torch.full((m, m), m, dtype=torch.long)  # m = unreachable (the graphs are connected)
    reached = torch.eye(m, dtype=torch.bool)
    dist[reached] = 0
    hops = 0
    while True:  # one round per hop: the graph's diameter, a handful
        hops += 1
        new = (reached.float() @ adj.float() > 0) & ~reached
        if not bool(new.any()):
            return dist
        dist[new] = hops
        reached |= new


def build_graph(
    points: torch.Tensor,
    hop_m: float,
    pool: torch.Tensor,
    deployment: torch.Tensor | None = None,
    diagnostics: dict | None = None,
    meta: dict | None = None,
) -> WaypointGraph:
    """Repair connectivity, build the neighbour table, check every node can move."""
    # a waypoint with nothing (waypoint or pool point) within one hop cannot be bridged
    d = torch.cdist(points, torch.cat([points, pool]))
    isolated = ((d <= hop_m) & (d > 0)).sum(1) == 0
    if points.shape[0] > 1 and bool(isolated.any()):
        raise ConfigError(
            "scenario.v_max_mps",
            f"x scenario.slot_s = {hop_m:g} m (the hop radius) leaves waypoint {int(isolated.nonzero()[0])} with no neighbour but itself",
        )
    components_before = num_components(points, hop_m)
    points, added = connect(points, pool, hop_m)
    neighbours, mask = neighbour_table(points, hop_m)
    meta = dict(meta or {})
    meta.update(components_before_repair=components_before, bridging_added=added, components=num_components(points, hop_m))
    return WaypointGraph(points, neighbours, mask, hop_m, deployment, dict(diagnostics or {}), meta)


def assign_targets(start: torch.Tensor, targets: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """Which target waypoint each UAV flies to: the assignment of ``targets`` (``[N]`` for every
    row, or one row of targets per start ``[R, N]``) to the UAVs at ``start`` ``[R, N]`` with the
    fewest total hops, ``[R, N]`` (first of ties)."""
    r, n = start.shape
    targets = targets.expand(r, n)
    if math.factorial(n) <= 40320:  # N <= 8: every permutation at once
        perms = torch.tensor(list(itertools.permutations(range(n))), dtype=torch.long)  # [P, N]
        cost = dist[start.unsqueeze(1), targets[:, perms]].sum(-1)  # [R, P]
        return targets.gather(1, perms[cost.argmin(1)])
    from scipy.optimize import linear_sum_assignment

    out = torch.empty_like(start)
    for i in range(r):  # large fleets: the Hungarian method, one start deployment at a time
        rows, cols = linear_sum_assignment(dist[start[i].unsqueeze(1), targets[i].unsqueeze(0)].numpy())
        out[i, torch.as_tensor(rows)] = targets[i, torch.as_tensor(cols)]
    return out
