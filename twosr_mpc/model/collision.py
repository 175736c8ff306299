"""Self-collision of the body: the LU blocks against each other, the segments and the links
(numpy, in the body frame)."""

from __future__ import annotations

import math

import numpy as np

from twosr_mpc.config.params import Geometry, Robot
from twosr_mpc.model.geometry import arc_body
from twosr_mpc.model.modes import as_q

__all__ = ["lus_overlap", "self_collision", "COLLISION_ARC_POINTS"]


def _separated(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two convex polygons (vertices in order) have a separating axis among their
    edge normals (the separating axis theorem; touching counts as separated)."""
    for poly in (a, b):
        edges = np.diff(np.vstack([poly, poly[:1]]), axis=0)
        for nx, ny in np.column_stack([-edges[:, 1], edges[:, 0]]):
            pa, pb = a @ (nx, ny), b @ (nx, ny)
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return True
    return False


def lus_overlap(q: object, robot: Robot) -> bool:
    """Whether the two LU blocks overlap at q (the segments curled so far that the units would
    pass through each other: no such configuration is physical)."""
    qa = as_q(q)
    g = robot.geometry
    arcs = {j: arc_body(float(qa[2 + j]), j, g, 2) for j in (1, 2)}  # the ends suffice
    return _blocks_overlap(_block_frames(arcs, qa, g), g.block_side_m / 2.0)


#: Points along each segment in the self-collision check (the chords of an arc curled to the
#: full 2 pi / l stray at most 0.06 mm from it).
COLLISION_ARC_POINTS = 25


def _block_frames(arcs: dict[int, np.ndarray], q: np.ndarray,
                  geometry: Geometry) -> list[tuple[float, float, float]]:
    """Centre (x, y) and angle of each LU block in {b0}, from the end of its segment's arc
    (``arcs[j]``, from :func:`arc_body`) and the end frame's angle."""
    out = []
    for j, sign in ((1, -1.0), (2, 1.0)):
        end_x, end_y = arcs[j][-1]
        th = sign * float(q[2 + j]) * geometry.segment_length_m
        reach = sign * (geometry.end_link_m + geometry.block_side_m / 2.0)
        out.append((float(end_x) + reach * math.cos(th), float(end_y) + reach * math.sin(th),
                    th))
    return out


def _edges_enter_square(p0: np.ndarray, p1: np.ndarray, centre_angle: tuple[float, float, float],
                        half: float) -> np.ndarray:
    """Which edges p0[i] -> p1[i] pass through the inside of a square (Liang-Barsky clipping of
    every edge at once, in the square's own frame; touching the boundary does not count)."""
    cx, cy, th = centre_angle
    c, s = math.cos(th), math.sin(th)
    rot = np.array([[c, -s], [s, c]])  # local = (p - centre) @ rot
    a = (p0 - (cx, cy)) @ rot
    d = (p1 - p0) @ rot
    # the four boundaries as  p t <= q :  -dx t <= ax + h,  dx t <= h - ax,  likewise in y
    pp = np.concatenate([-d, d], axis=1)
    qq = np.concatenate([a + half, half - a], axis=1)
    parallel = pp == 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t = qq / np.where(parallel, 1.0, pp)
    t_in = np.max(np.where(~parallel & (pp < 0.0), t, 0.0), axis=1)
    t_out = np.min(np.where(~parallel & (pp > 0.0), t, 1.0), axis=1)
    outside = np.any(parallel & (qq <= 0.0), axis=1)
    return ~outside & (t_in < t_out)


def _polylines_cross(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether any edge of polyline a properly crosses any edge of polyline b."""
    a0, a1, b0, b1 = a[:-1, None], a[1:, None], b[None, :-1], b[None, 1:]

    def orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    return bool(np.any((orient(a0, a1, b0) * orient(a0, a1, b1) < 0)
                       & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)))


def _block_corners(centre_angle: tuple[float, float, float], half: float) -> np.ndarray:
    cx, cy, th = centre_angle
    c, s = math.cos(th), math.sin(th)
    square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
    return square @ np.array([[c, s], [-s, c]]) + (cx, cy)


def _blocks_overlap(blocks: list[tuple[float, float, float]], half: float) -> bool:
    return not _separated(_block_corners(blocks[0], half), _block_corners(blocks[1], half))


def self_collision(q: object, robot: Robot) -> str | None:
    """The first pair of body parts that pass through each other at q, or ``None``.

    Checked: the two LU blocks against each other (the separating-axis test of
    :func:`lus_overlap`); each block against the other half of the body (its segment and end
    link) and the middle link; and the two segments against each other. A part against its own
    neighbours (a segment against its own end link and block, which the end link keeps apart)
    is not checked. Only the shape counts, so the check runs in the body frame, in numpy.
    Returns a name such as ``"lu1/segment2"``.
    """
    qa = as_q(q)
    g = robot.geometry
    arcs = {j: arc_body(float(qa[2 + j]), j, g, COLLISION_ARC_POINTS) for j in (1, 2)}
    blocks = _block_frames(arcs, qa, g)
    half = g.block_side_m / 2.0
    if _blocks_overlap(blocks, half):
        return "lu1/lu2"
    half_link = g.middle_link_m / 2.0
    names, starts, ends = [], [], []
    for j in (1, 2):
        cx, cy, th = blocks[j - 1]
        sign = -1.0 if j == 1 else 1.0
        inner = (cx - sign * half * math.cos(th), cy - sign * half * math.sin(th))
        pieces = ((f"segment{j}", arcs[j][:-1], arcs[j][1:]),
                  (f"end_link{j}", arcs[j][-1:], np.array([inner])))
        for name, a0, a1 in pieces:
            names += [name] * len(a0)
            starts.append(a0)
            ends.append(a1)
    names.append("middle_link")
    starts.append(np.array([[-half_link, 0.0]]))
    ends.append(np.array([[half_link, 0.0]]))
    p0, p1 = np.vstack(starts), np.vstack(ends)
    n_half = COLLISION_ARC_POINTS  # edges of one half: the segment's chords and its end link
    reach = half * math.sqrt(2.0)  # the block's circumradius
    for j in (1, 2):
        other = slice(n_half, 2 * n_half) if j == 1 else slice(0, n_half)
        keep = np.zeros(len(names), dtype=bool)
        keep[other] = True
        keep[-1] = True  # the middle link
        # an edge whose nearest point is beyond the circumradius cannot enter: skip the rest
        near = keep & (_edge_distance(p0, p1, blocks[j - 1][:2]) < reach)
        if near.any():
            hit = np.flatnonzero(near)[
                _edges_enter_square(p0[near], p1[near], blocks[j - 1], half)]
            if hit.size:
                return f"lu{j}/{names[hit[0]]}"
    a1, a2 = arcs[1], arcs[2]
    if (a1[:, 0].max() >= a2[:, 0].min() and a1[:, 1].max() >= a2[:, 1].min()
            and a2[:, 1].max() >= a1[:, 1].min() and _polylines_cross(a1, a2)):
        return "segment1/segment2"
    return None


def _edge_distance(p0: np.ndarray, p1: np.ndarray, point: tuple[float, ...]) -> np.ndarray:
    """Distance from a point to each edge p0[i] -> p1[i]."""
    d = p1 - p0
    rel = np.asarray(point) - p0
    length2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", rel, d) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
    return np.hypot(*(rel - t[:, None] * d).T)
