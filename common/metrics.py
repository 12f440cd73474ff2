"""Per-step metrics (paper Sec. 5), pure functions registered by name.

All are evaluated on the configuration a step starts from: agent positions p(k), targets o(k) and
Q(k) (the rectangle of the fictitious boundaries, or the fixed area).

- ``cost_H``: H = Σ_i ∫_{V_i ∩ Q} min(|q − p_i|², s²) φ(q) dq (paper Eq. 1 with the limited
  sensing f of Sec. 3.2), V_i the full Voronoi cell; φ = 1 for boundaries/static, the importance
  density for importance.  Computed exactly on the fan (``common.geometry.density``).
- ``sum_dist_to_center`` / ``mean_dist_to_center``: Σ_i |p_i − O| (paper Eq. 13) and its mean, O
  the targets' centre.
- ``targets_covered``: targets within s of some agent.
- ``connected`` (1/0): the r-disk graph of the *true* positions p(k) is connected (the
  paper's guarantee; with localisation noise or best-effort delivery the robots act on what they
  believe and received, so it can break), ``mst_length``, ``min_agent_spacing``.
- ``max_tree_link_ratio``: the longest link of the tree the agents kept (the record's MST edges)
  measured between true positions, over r: above 1 a tree link is broken; ``nan`` without links.
- ``tree_components``: the components of the forest the agents kept (the record's MST edges over
  its agents): 1 when it spans the team.  Above 1 nothing holds the parts together for a step
  (best effort: links whose beacons were lost are not in the graph GHS sees), so the true graph
  may split although every kept link holds (``max_tree_link_ratio`` ≤ 1).
- ``beacons_missing`` / ``beacons_stale``: best-effort delivery, over all agents, the beacons of
  the radio range that did not arrive, and those replaced by a stale copy (``nan`` when
  delivery is reliable).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from covtrack.common.geometry.density import gaussian_moments, uniform_moments
from covtrack.common.geometry.mst import components, disk_graph, prim
from covtrack.common.geometry.voronoi import fan, limited_cell
from covtrack.common.types import Point


@dataclass(frozen=True, slots=True)
class View:
    """What the metrics see of one step."""

    positions: dict[int, Point]
    targets: list[Point]
    region: tuple[float, float, float, float] | None  # Q(k) or the fixed area
    sensing_radius: float
    comm_radius: float
    method: str
    sigma2: float
    tree_edges: tuple[tuple[int, int], ...] = ()  # the MST edges the agents kept
    beacons_missing: int | None = None  # best effort only (None: reliable delivery)
    beacons_stale: int | None = None


REGISTRY: dict[str, Callable[[View], float]] = {}


def metric(fn: Callable[[View], float]) -> Callable[[View], float]:
    REGISTRY[fn.__name__] = fn
    return fn


def evaluate(view: View) -> dict[str, float]:
    return {name: float(fn(view)) for name, fn in REGISTRY.items()}


def _center(view: View) -> Point | None:
    if not view.targets:
        return None
    n = len(view.targets)
    return (sum(t[0] for t in view.targets) / n, sum(t[1] for t in view.targets) / n)


@metric
def cost_H(view: View) -> float:  # noqa: N802 - the paper's name
    if view.region is None:
        return math.nan
    s = view.sensing_radius
    total = 0.0
    for i, p in view.positions.items():
        others = [(j, q) for j, q in view.positions.items() if j != i]
        cell = limited_cell(p, math.inf, others, view.region)  # V_i ∩ Q
        inside = fan(list(cell.polygon), list(cell.tags), s)  # V_i ∩ Q ∩ B(p_i, s)
        if view.method == "importance":
            w = gaussian_moments(cell, view.targets, view.sigma2, pieces=inside, radius=s)
            c = gaussian_moments(cell, view.targets, view.sigma2, pieces=cell.pieces)
            total += w.polar * math.exp(w.log_scale) + s * s * (
                c.mass * math.exp(c.log_scale) - w.mass * math.exp(w.log_scale))
        else:
            w = uniform_moments(inside, s)
            c = uniform_moments(cell.pieces, s)
            total += w.polar + s * s * (c.mass - w.mass)
    return total


@metric
def sum_dist_to_center(view: View) -> float:
    o = _center(view)
    if o is None:
        return math.nan
    return sum(math.hypot(p[0] - o[0], p[1] - o[1]) for p in view.positions.values())


@metric
def mean_dist_to_center(view: View) -> float:
    return sum_dist_to_center(view) / max(1, len(view.positions))


@metric
def targets_covered(view: View) -> float:
    s = view.sensing_radius
    pts = list(view.positions.values())
    return sum(
        1 for t in view.targets if any(math.hypot(t[0] - p[0], t[1] - p[1]) <= s for p in pts)
    )


@metric
def connected(view: View) -> float:
    return 1.0 if len(components(disk_graph(view.positions, view.comm_radius))) == 1 else 0.0


@metric
def mst_length(view: View) -> float:
    adj = disk_graph(view.positions, view.comm_radius)
    return sum(adj[i][j][0] for i, j in prim(adj))


@metric
def min_agent_spacing(view: View) -> float:
    pts = sorted(view.positions.items())
    if len(pts) < 2:
        return math.nan
    if len(pts) > 64:
        from scipy.spatial import cKDTree

        d, _ = cKDTree([p for _, p in pts]).query([p for _, p in pts], k=2)
        return float(d[:, 1].min())
    return min(
        math.hypot(a[0] - b[0], a[1] - b[1])
        for n, (_, a) in enumerate(pts) for _, b in pts[n + 1:]
    )


@metric
def max_tree_link_ratio(view: View) -> float:
    p = view.positions
    links = [math.hypot(p[i][0] - p[j][0], p[i][1] - p[j][1]) for i, j in view.tree_edges
             if i in p and j in p]
    return max(links) / view.comm_radius if links else math.nan


@metric
def tree_components(view: View) -> float:
    adj: dict[int, dict] = {i: {} for i in view.positions}
    for i, j in view.tree_edges:
        if i in adj and j in adj:
            adj[i][j] = adj[j][i] = None
    return float(len(components(adj)))


@metric
def beacons_missing(view: View) -> float:
    return math.nan if view.beacons_missing is None else float(view.beacons_missing)


@metric
def beacons_stale(view: View) -> float:
    return math.nan if view.beacons_stale is None else float(view.beacons_stale)
