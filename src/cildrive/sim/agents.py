"""Moving agents (pedestrians, cars): where each one is, in each of N batched episodes.

An agent of the scene (:class:`cildrive.sim.scene.Agent`) follows its path at its speeds
from the moment its start trigger fires. Its pose is a function of the time since then
alone, so every episode, batch slot and run with the same ego trajectory sees it move
alike, to the bit:

- :class:`AgentTrack` turns one agent into a table of (time, distance along the path)
  sampled every :data:`SAMPLE_M` metres, the time integrated exactly for speeds linear in
  distance (``dt = ds / v`` has the closed form ``ln(v1 / v0) ds / (v1 - v0)``), and
  answers :meth:`AgentTrack.pose` for any elapsed time: ``once`` stays at the end,
  ``loop`` goes on from the last point back to the first, ``back_and_forth`` walks the
  path reversed, then forwards again.
- :class:`AgentWorld` holds the trigger times of N episodes and advances them every
  physics step: an agent starts at the first physics step at which the episode has run
  ``start_after_s`` and, if the agent has ``start_within_m``, the ego car's rear axle is
  that close to the agent.

Agents do not see anything: they neither stop for the ego car nor avoid obstacles. The
ego car's footprint touching an agent's is a crash of kind ``agent``
(:mod:`cildrive.sim.collision`).
"""

from __future__ import annotations

import math

import numpy as np

from cildrive.sim.scene import Agent, AgentRepeat, Scene, rectangle

SAMPLE_M = 0.05  # [m] the path's sampling for the time table


class AgentTrack:
    """One agent's motion: pose and speed for a time since its start."""

    def __init__(self, agent: Agent):
        self.agent = agent
        pts = np.asarray(agent.path, np.float64)
        speeds = np.broadcast_to(np.asarray(agent.speeds_mps, np.float64), (len(pts),))
        if agent.repeat is AgentRepeat.LOOP and math.dist(agent.path[0], agent.path[-1]) > 1e-9:
            pts, speeds = np.vstack([pts, pts[:1]]), np.append(speeds, speeds[0])
        elif agent.repeat is AgentRepeat.BACK_AND_FORTH:
            pts, speeds = np.vstack([pts, pts[-2::-1]]), np.append(speeds, speeds[-2::-1])
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        # sample every SAMPLE_M within each segment (and at each point)
        s = np.unique(np.concatenate([arc, np.arange(0.0, arc[-1], SAMPLE_M)]))
        v = np.interp(s, arc, speeds)
        ds, v0, v1 = np.diff(s), v[:-1], v[1:]
        dv = v1 - v0
        same = np.abs(dv) < 1e-9 * v0
        dt = np.where(same, ds / v0, ds * np.log(v1 / v0) / np.where(same, 1.0, dv))
        self.s = s
        self.t = np.concatenate([[0.0], np.cumsum(dt)])
        self.v = v
        self.arc, self.points = arc, pts
        seg_dir = np.diff(pts, axis=0)
        self.seg_yaw = np.arctan2(seg_dir[:, 1], seg_dir[:, 0])
        self.duration_s = float(self.t[-1])  # of one pass (once) or one cycle
        self.length_m = float(arc[-1])
        self.footprint_local = rectangle(agent.length_m, agent.width_m)
        self.radius_m = 0.5 * math.hypot(agent.length_m, agent.width_m)

    def pose(self, elapsed_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Poses (..., 3) [x, y, yaw] and speeds (...,) [m/s] after ``elapsed_s`` (...,)
        seconds of motion (NaN or negative: not started, at the first point)."""
        e = np.asarray(elapsed_s, np.float64)
        started = np.isfinite(e) & (e > 0.0)
        e = np.where(started, e, 0.0)
        if self.agent.repeat is AgentRepeat.ONCE:
            done = e >= self.duration_s
            e = np.minimum(e, self.duration_s)
        else:
            done = np.zeros(e.shape, bool)
            e = np.mod(e, self.duration_s)
        s = np.interp(e, self.t, self.s)
        x = np.interp(s, self.arc, self.points[:, 0])
        y = np.interp(s, self.arc, self.points[:, 1])
        k = np.clip(np.searchsorted(self.arc, s, side="right") - 1, 0, len(self.seg_yaw) - 1)
        yaw = self.seg_yaw[k] + (math.pi if self.agent.reverse else 0.0)
        speed = np.where(started & ~done, np.interp(s, self.s, self.v), 0.0)
        return np.stack([x, y, yaw], axis=-1), speed


class AgentWorld:
    """The agents of one scene in N episodes: trigger times, poses, footprints."""

    def __init__(self, scene: Scene, n: int, physics_dt_s: float):
        self.tracks = [AgentTrack(a) for a in scene.agents]
        self.n, self.dt = n, physics_dt_s
        a = len(self.tracks)
        self.after_s = np.array([t.agent.start_after_s for t in self.tracks])
        within = [t.agent.start_within_m for t in self.tracks]
        self.within_m = np.array([math.inf if w is None else w for w in within])
        self.steps = np.zeros(n, np.int64)  # physics steps of each episode so far
        self.start_step = np.full((n, a), -1, np.int64)  # step at which each agent started
        self.poses = np.zeros((n, a, 3))
        self.speeds = np.zeros((n, a))
        rest, _ = self._poses(np.full((1, a), np.nan))
        self.rest = rest[0]  # (A, 3): where each agent stands before its start
        self.poses[:] = self.rest

    @property
    def count(self) -> int:
        return len(self.tracks)

    def reset(self, i: int) -> None:
        """Episode ``i`` starts: every agent back at its first point, not started."""
        self.steps[i] = 0
        self.start_step[i] = -1
        self.poses[i] = self.rest
        self.speeds[i] = 0.0

    def advance(self, indices: np.ndarray, ego_xy: np.ndarray) -> None:
        """One physics step of the episodes ``indices``; ``ego_xy`` (len(indices), 2) is
        each one's ego rear axle at the start of the step (for the triggers)."""
        if not self.tracks or len(indices) == 0:
            return
        idx = np.asarray(indices, np.int64)
        now = self.steps[idx] * self.dt  # [s] the time at the start of this step
        waiting = self.start_step[idx] < 0
        near = np.linalg.norm(self.poses[idx, :, :2] - ego_xy[:, None, :], axis=-1)
        fire = waiting & (now[:, None] >= self.after_s - 1e-9) & (near <= self.within_m)
        rows, cols = np.nonzero(fire)
        self.start_step[idx[rows], cols] = self.steps[idx[rows]]
        self.steps[idx] += 1
        for j, track in enumerate(self.tracks):  # those not started stay where they stand
            moving = idx[self.start_step[idx, j] >= 0]
            if len(moving):
                elapsed = (self.steps[moving] - self.start_step[moving, j]) * self.dt
                self.poses[moving, j], self.speeds[moving, j] = track.pose(elapsed)

    def _poses(self, elapsed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        poses = np.empty((*elapsed.shape, 3))
        speeds = np.empty(elapsed.shape)
        for j, track in enumerate(self.tracks):
            poses[:, j], speeds[:, j] = track.pose(elapsed[:, j])
        return poses, speeds

    def footprints(self, indices: np.ndarray) -> np.ndarray:
        """Corners (len(indices), A, 4, 2) [m] of every agent in those episodes."""
        p = self.poses[np.asarray(indices, np.int64)]
        c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
        local = np.stack([t.footprint_local for t in self.tracks])  # (A, 4, 2)
        x = p[..., None, 0] + c[..., None] * local[..., 0] - s[..., None] * local[..., 1]
        y = p[..., None, 1] + s[..., None] * local[..., 0] + c[..., None] * local[..., 1]
        return np.stack([x, y], axis=-1)

    def started(self, i: int) -> np.ndarray:
        """(A,) bool: which agents of episode ``i`` have started."""
        return self.start_step[i] >= 0

    def describe(self, i: int) -> list[dict[str, float | str | bool]]:
        """Episode ``i``'s agents as plain values, for ``info`` dicts."""
        return [{"id": t.agent.id, "kind": t.agent.kind.value,
                 "x": float(self.poses[i, j, 0]), "y": float(self.poses[i, j, 1]),
                 "yaw": float(self.poses[i, j, 2]), "speed_mps": float(self.speeds[i, j]),
                 "started": bool(self.start_step[i, j] >= 0)}
                for j, t in enumerate(self.tracks)]
