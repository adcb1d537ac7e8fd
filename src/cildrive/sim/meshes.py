"""What the camera draws, built once from a :class:`~cildrive.sim.scene.Scene`, without OpenGL.

Plain numpy arrays that :mod:`cildrive.sim.camera` uploads:

* :func:`ground_mesh`: the ground as a fixed mesh in the camera's frame; its texture,
  :func:`~cildrive.sim.ground.ground_image`, lives in :mod:`cildrive.sim.ground` (and is
  importable from here, with :func:`~cildrive.sim.ground.encode` and
  :class:`~cildrive.sim.ground.GroundImage`).
* :func:`obstacle_mesh`: every obstacle as indexed triangles with face normals (parked
  cars as a body darkening towards the ground and a tapered cabin with dark windows),
  sorted along a space-filling curve so that what one camera sees is a few contiguous
  index ranges; :meth:`ObstacleMesh.visible` and :func:`draw_commands` turn poses into
  those ranges.
* :func:`agent_mesh`: every moving agent in its own frame (pedestrians with legs, arms
  and a head; cars like parked ones), placed per camera by the renderer.

Units: metres, world frame x east, y north, z up. Colours: linear RGB in [0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from cildrive.sim.ground import GroundImage, encode, ground_image
from cildrive.sim.scene import Agent, AgentKind, Obstacle, ObstacleKind, ObstacleShape, Scene

__all__ = ["AgentMesh", "GroundImage", "ObstacleMesh", "agent_mesh", "draw_commands", "encode",
           "ground_image", "ground_mesh", "obstacle_mesh"]


@dataclass(frozen=True)
class ObstacleMesh:
    """All obstacles as indexed triangles; obstacle ``k`` of ``order`` owns a contiguous range."""

    vertices: np.ndarray  # (V, 12) float32: position, face normal, linear colour, jitter seed
    indices: np.ndarray  # (I,) uint32, counter-clockwise seen from outside
    index_start: np.ndarray  # (M + 1,) int64: obstacle k's indices [start[k], start[k + 1])
    centre_xy_m: np.ndarray  # (M, 2) float64, in mesh order
    radius_m: np.ndarray  # (M,) float64: bounding circle of the footprint
    height_m: np.ndarray  # (M,) float64
    order: np.ndarray  # (M,) int64: scene.obstacles index of each mesh obstacle

    def visible(self, poses: np.ndarray, *, mount_xyz_m: tuple[float, float, float],
                pitch_rad: float, half_fov_tan: float, near_m: float, far_m: float
                ) -> np.ndarray:
        """(N, M) bool: may obstacle m appear in the camera of vehicle pose n?

        Conservative: each obstacle's bounding cylinder against the frustum's side, near
        and far planes of a camera mounted at ``mount_xyz_m`` (vehicle frame) and pitched
        down by ``pitch_rad``; the top and bottom planes are not tested.
        """
        mx, my, mz = mount_xyz_m
        c, s = np.cos(poses[:, 2])[:, None], np.sin(poses[:, 2])[:, None]
        dx = self.centre_xy_m[None, :, 0] - (poses[:, 0:1] + c * mx - s * my)
        dy = self.centre_xy_m[None, :, 1] - (poses[:, 1:2] + s * mx + c * my)
        ahead = dx * c + dy * s  # horizontal distance along the heading [m]
        lateral = dx * s - dy * c  # to the right [m]
        cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
        # The optical axis dips by the pitch: heights between 0 and the obstacle's top
        # shift a point's depth by sin(pitch) * (camera height - point height).
        dz = np.stack([np.full_like(self.height_m, sp * mz), sp * (mz - self.height_m)])
        z_hi, z_lo = dz.max(axis=0), dz.min(axis=0)
        r = self.radius_m
        depth_hi = cp * (ahead + r) + z_hi
        depth_lo = cp * (ahead - r) + z_lo
        side = half_fov_tan * (cp * ahead + z_hi) + math.sqrt(1.0 + (half_fov_tan * cp) ** 2) * r
        return (depth_hi >= near_m) & (depth_lo <= far_m) & (np.abs(lateral) <= side)


MERGE_GAP_INDICES = 360  # draw up to this many culled indices rather than issue another draw


def draw_commands(index_start: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Indirect draw commands (K, 5) uint32 (count, instances, first, base vertex, base
    instance): one per run of visible obstacles of each camera, the camera as instance."""
    k, m = visible.shape
    padded = np.zeros((k, m + 2), np.int8)
    padded[:, 1:-1] = visible
    edges = np.diff(padded, axis=1)
    cam, first = np.nonzero(edges == 1)
    _, last = np.nonzero(edges == -1)  # exclusive
    if len(first) == 0:
        return np.zeros((0, 5), np.uint32)
    i0, i1 = index_start[first], index_start[last]
    # Merge runs of one camera separated by a few culled indices: fewer, longer draws.
    join = (cam[1:] == cam[:-1]) & (i0[1:] - i1[:-1] <= MERGE_GAP_INDICES)
    i0, cam = i0[np.concatenate([[True], ~join])], cam[np.concatenate([[True], ~join])]
    i1 = i1[np.concatenate([~join, [True]])]
    out = np.zeros((len(i0), 5), np.uint32)
    out[:, 0], out[:, 1], out[:, 2], out[:, 4] = i1 - i0, 1, i0, cam
    return out


# ------------------------------------------------------------------------ ground mesh
GROUND_REACH_M = 20000.0  # the ground mesh ends within 0.01 deg of the horizon


def ground_mesh(*, half_fov_tan: float, aspect: float, mount_z_m: float, pitch_rad: float,
                to_clip: np.ndarray, rows: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The ground as a fixed mesh in the camera's frame, for cameras without roll.

    Rows of two vertices, evenly spaced from the image's bottom edge up to just below the
    horizon (or to the top edge): vertices (2 rows, 6) float32 = clip position at depth 1
    (``to_clip``: world to clip for a camera at x = y = 0 looking along +x) and the ground
    point seen [ahead, left] in metres; and triangle indices int32. Screen-sized triangles
    need no clipping, which would cost huge ground triangles their precision.
    """
    tv, h = half_fov_tan / aspect, mount_z_m
    dip_bottom = pitch_rad + math.atan(tv)  # the bottom rays' angle below horizontal
    if dip_bottom <= 0.0 or h / math.tan(dip_bottom) >= GROUND_REACH_M:
        return np.zeros((0, 6), np.float32), np.zeros(0, np.int32)  # no ground in view
    dip_top = pitch_rad - math.atan(tv)
    if dip_top > 0.0 and h / math.tan(dip_top) < GROUND_REACH_M:
        y_top = 1.0
    else:  # the horizon is in view
        y_top = math.tan(pitch_rad - math.atan(h / GROUND_REACH_M)) / tv
    y = np.linspace(-1.0, y_top, rows)
    ahead = h / np.tan(pitch_rad - np.arctan(y * tv))
    depth = ahead * math.cos(pitch_rad) + h * math.sin(pitch_rad)  # along the optical axis
    right = np.stack([-half_fov_tan * depth, half_fov_tan * depth], axis=1).ravel()
    local = np.stack([np.repeat(ahead, 2), -right], axis=1)
    points = np.column_stack([local, np.zeros(len(local)), np.ones(len(local))])
    clip = points @ np.asarray(to_clip, np.float64).T
    clip[:, 2] = clip[:, 3]  # depth 1: behind every obstacle
    indices = np.arange(rows - 1)[:, None] * 2 + np.array([0, 1, 3, 0, 3, 2])
    return np.hstack([clip, local]).astype(np.float32), indices.astype(np.int32).ravel()


# ---------------------------------------------------------------------- obstacle mesh
GLASS_RGB = (0.025, 0.03, 0.04)
UNDERBODY_RGB = (0.025, 0.025, 0.025)
ROUND_SIDES = 16  # facets of cylinders and cones


class _MeshBuilder:
    """Collects flat-shaded convex faces as (vertices, indices)."""

    def __init__(self) -> None:
        self.verts: list[np.ndarray] = []
        self.idx: list[np.ndarray] = []
        self.n = 0

    def face(self, corners: np.ndarray, colour: ArrayLike, seed: ArrayLike) -> None:
        """A planar convex polygon (K, 3), counter-clockwise seen from outside, in one
        colour (3,) or one per corner (K, 3)."""
        normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        normal /= np.linalg.norm(normal)
        k = len(corners)
        block = np.empty((k, 12), np.float32)
        block[:, 0:3], block[:, 3:6], block[:, 6:9], block[:, 9:12] = corners, normal, colour, seed
        self.verts.append(block)
        fan = np.stack([np.zeros(k - 2), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        self.idx.append((fan + self.n).astype(np.uint32).ravel())
        self.n += k

    def prism(self, ring: np.ndarray, z0: float, z1: float, side: ArrayLike, top: ArrayLike,
              seed: ArrayLike, top_ring: np.ndarray | None = None) -> None:
        """A convex footprint ``ring`` (K, 2, CCW) extruded from z0 to z1, with sides and a
        top (no bottom); ``top_ring`` (edges parallel to ``ring``'s) tapers it. ``side`` is
        one colour or a (bottom, top) pair of colours."""
        k = len(ring)
        upper = ring if top_ring is None else top_ring
        bottom, top_c = (side, side) if np.ndim(side) == 1 else np.asarray(side)
        colours = np.array([bottom, bottom, top_c, top_c], np.float32)
        for i in range(k):
            j = (i + 1) % k
            quad = np.array([[*ring[i], z0], [*ring[j], z0], [*upper[j], z1], [*upper[i], z1]])
            self.face(quad, colours, seed)
        self.face(np.column_stack([upper, np.full(k, z1)]), top, seed)

    def cone(self, ring: np.ndarray, apex: np.ndarray, colour: ArrayLike,
             seed: ArrayLike) -> None:
        k = len(ring)
        for i in range(k):
            a, b = ring[i], ring[(i + 1) % k]
            self.face(np.array([[*a, 0.0], [*b, 0.0], apex]), colour, seed)


def obstacle_mesh(scene: Scene) -> ObstacleMesh:
    """Build every obstacle's solid; cars get an underbody, a body and a windowed cabin."""
    obstacles = scene.obstacles
    seeds = np.random.default_rng(12345).random((len(obstacles), 3))
    centres = np.array([[o.pose.x, o.pose.y] for o in obstacles], np.float64).reshape(-1, 2)
    order = _spatial_order(centres)
    mb = _MeshBuilder()
    starts = [0]
    for k in order:
        _add_obstacle(mb, obstacles[k], seeds[k])
        starts.append(sum(len(i) for i in mb.idx))
    verts = np.concatenate(mb.verts) if mb.verts else np.zeros((0, 12), np.float32)
    idx = np.concatenate(mb.idx) if mb.idx else np.zeros(0, np.uint32)
    return ObstacleMesh(
        vertices=verts, indices=idx, index_start=np.asarray(starts, np.int64),
        centre_xy_m=centres[order],
        radius_m=np.array([0.5 * math.hypot(obstacles[k].length_m, obstacles[k].width_m)
                           for k in order], np.float64),
        height_m=np.array([obstacles[k].height_m for k in order], np.float64),
        order=np.asarray(order, np.int64),
    )


def _add_obstacle(mb: _MeshBuilder, ob: Obstacle, seed: np.ndarray) -> None:
    x, y, yaw = ob.pose.x, ob.pose.y, ob.pose.yaw
    L, W, H, c = ob.length_m, ob.width_m, ob.height_m, ob.colour

    def rect(length: float, width: float, dx: float = 0.0) -> np.ndarray:
        hl, hw = 0.5 * length, 0.5 * width
        local = np.array([[-hl + dx, -hw], [hl + dx, -hw], [hl + dx, hw], [-hl + dx, hw]])
        return _place(local, x, y, yaw)

    if ob.shape is ObstacleShape.BOX and ob.kind is ObstacleKind.PARKED_CAR:
        # A body whose sides darken towards the ground (wheels, shadow), and a cabin that
        # narrows towards its roof, with dark windows all round.
        mb.prism(rect(L, W), 0.0, 0.58 * H, (UNDERBODY_RGB, c), c, seed)
        mb.prism(rect(0.55 * L, 0.86 * W, -0.06 * L), 0.58 * H, H, GLASS_RGB, c, seed,
                 top_ring=rect(0.4 * L, 0.74 * W, -0.09 * L))
    elif ob.shape is ObstacleShape.BOX:
        mb.prism(rect(L, W), 0.0, H, c, c, seed)
    else:
        t = np.linspace(0.0, 2.0 * math.pi, ROUND_SIDES, endpoint=False)
        ring = _place(np.stack([0.5 * L * np.cos(t), 0.5 * W * np.sin(t)], axis=1), x, y, yaw)
        if ob.shape is ObstacleShape.CYLINDER:
            mb.prism(ring, 0.0, H, c, c, seed)
        else:
            mb.cone(ring, np.array([x, y, H]), c, seed)


def _place(local: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + (x, y)


def _spatial_order(centres: np.ndarray, cell_m: float = 6.0) -> np.ndarray:
    """Indices sorting points along a Morton (Z-order) curve of ``cell_m`` cells."""
    if len(centres) == 0:
        return np.zeros(0, np.int64)
    cells = np.floor((centres - centres.min(axis=0)) / cell_m).astype(np.uint64)
    cells = np.minimum(cells, 0xFFFF)
    code = np.zeros(len(centres), np.uint64)
    for bit in range(16):
        for axis in range(2):
            code |= ((cells[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(2 * bit + axis)
    return np.argsort(code, kind="stable")


# ------------------------------------------------------------------------- agent mesh
SKIN_RGB = (0.5, 0.34, 0.25)
HAIR_RGB = (0.06, 0.045, 0.035)
TROUSERS_RGB = (0.05, 0.055, 0.07)


@dataclass(frozen=True)
class AgentMesh:
    """Every moving agent's solid in its own frame (x forward, y left, z up), as indexed
    triangles; the renderer places agent ``a``'s vertices at that agent's pose per camera."""

    vertices: np.ndarray  # (V, 13) float32: position, normal, linear colour, seed, agent
    indices: np.ndarray  # (I,) uint32, counter-clockwise seen from outside


def agent_mesh(agents: tuple[Agent, ...]) -> AgentMesh:
    """Pedestrians as legs, a torso with arms and a head with hair; cars like parked cars
    (a body darkening towards the ground and a tapered cabin with dark windows)."""
    seeds = np.random.default_rng(54321).random((len(agents), 3))
    verts, idx, n = [], [], 0
    for k, agent in enumerate(agents):
        mb = _MeshBuilder()
        _add_agent(mb, agent, seeds[k])
        v = np.concatenate(mb.verts)
        verts.append(np.column_stack([v, np.full(len(v), k, np.float32)]))
        idx.append(np.concatenate(mb.idx) + np.uint32(n))
        n += len(v)
    if not verts:
        return AgentMesh(np.zeros((0, 13), np.float32), np.zeros(0, np.uint32))
    return AgentMesh(np.concatenate(verts).astype(np.float32), np.concatenate(idx))


def _add_agent(mb: _MeshBuilder, agent: Agent, seed: np.ndarray) -> None:
    L, W, H, c = agent.length_m, agent.width_m, agent.height_m, agent.colour

    def box(length: float, width: float, dx: float = 0.0, dy: float = 0.0) -> np.ndarray:
        hl, hw = 0.5 * length, 0.5 * width
        return np.array([[-hl + dx, -hw + dy], [hl + dx, -hw + dy], [hl + dx, hw + dy],
                         [-hl + dx, hw + dy]])

    if agent.kind is AgentKind.CAR:
        mb.prism(box(L, W), 0.0, 0.58 * H, (UNDERBODY_RGB, c), c, seed)
        mb.prism(box(0.55 * L, 0.86 * W, -0.06 * L), 0.58 * H, H, GLASS_RGB, c, seed,
                 top_ring=box(0.4 * L, 0.74 * W, -0.09 * L))
        return
    for side in (-1.0, 1.0):  # legs, and arms hanging beside the torso
        mb.prism(box(0.5 * L, 0.3 * W, dy=side * 0.2 * W), 0.0, 0.48 * H, TROUSERS_RGB,
                 TROUSERS_RGB, seed)
        mb.prism(box(0.4 * L, 0.16 * W, dy=side * 0.42 * W), 0.46 * H, 0.8 * H, c, c, seed)
    mb.prism(box(0.6 * L, 0.68 * W), 0.47 * H, 0.82 * H, c, c, seed)
    t = np.linspace(0.0, 2.0 * math.pi, 8, endpoint=False)
    r = 0.065 * H
    head = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    mb.prism(head, 0.84 * H, H, SKIN_RGB, HAIR_RGB, seed)
