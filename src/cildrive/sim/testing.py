"""Small hand-made scenes with known geometry, for tests, docs and quick experiments.

Each is exact by construction (straight polylines on the axes), so results can be
checked against closed forms: where a wall is hit, where a zone starts, which way a
turn goes.
"""

from __future__ import annotations

from cildrive.sim.scene import (
    Intersection,
    Node,
    Obstacle,
    ObstacleKind,
    ObstacleShape,
    Pose2D,
    Road,
    Scene,
    StartPose,
)

CROSSING_ARMS: dict[str, tuple[float, float]] = {
    "w": (-30.0, 0.0), "e": (30.0, 0.0), "s": (0.0, -30.0), "n": (0.0, 30.0),
}
TEE_ARMS: dict[str, tuple[float, float]] = {  # the stem points south
    "w": (-30.0, 0.0), "e": (30.0, 0.0), "s": (0.0, -30.0),
}


def corridor(length_m: float = 80.0, wall_at_m: float | None = None,
             width_m: float = 6.0) -> Scene:
    """A straight road along +x from 0 to ``length_m``, a start at x = 2 m facing +x, and
    optionally a wall 0.5 m thick across the whole road centred at x = ``wall_at_m``."""
    obstacles: tuple[Obstacle, ...] = ()
    if wall_at_m is not None:
        obstacles = (Obstacle(id="wall", kind=ObstacleKind.WALL,
                              pose=Pose2D(x=wall_at_m, y=0.0, yaw=0.0), length_m=0.5,
                              width_m=width_m, height_m=2.0, colour=(0.5, 0.5, 0.5),
                              shape=ObstacleShape.BOX),)
    return Scene(
        name="corridor",
        nodes=(Node(id="a", x=0.0, y=0.0), Node(id="b", x=length_m, y=0.0)),
        roads=(Road(id="ab", start="a", end="b", width_m=width_m,
                    points=((0.0, 0.0), (length_m, 0.0))),),
        obstacles=obstacles,
        starts=(StartPose(id="s", pose=Pose2D(x=2.0, y=0.0, yaw=0.0)),),
    )


def junction(arms: dict[str, tuple[float, float]] | None = None, *, width_m: float = 6.0,
             zone_half_m: float | None = 4.0) -> Scene:
    """Roads from a centre node ``c`` at the origin to each arm's end, a start 25 m out on
    the west arm facing the centre, and (unless ``zone_half_m`` is None) a square
    intersection zone of half-size ``zone_half_m`` around ``c``. Default: a crossing."""
    arms = CROSSING_ARMS if arms is None else arms
    nodes = (Node(id="c", x=0.0, y=0.0), *[Node(id=k, x=x, y=y) for k, (x, y) in arms.items()])
    roads = tuple(Road(id=f"c{k}", start="c", end=k, width_m=width_m, points=((0.0, 0.0), xy))
                  for k, xy in arms.items())
    zones: tuple[Intersection, ...] = ()
    if zone_half_m is not None:
        h = zone_half_m
        zones = (Intersection(id="z", node="c", polygon=((-h, -h), (h, -h), (h, h), (-h, h))),)
    return Scene(name="junction", nodes=nodes, roads=roads, intersections=zones,
                 starts=(StartPose(id="s", pose=Pose2D(x=-25.0, y=0.0, yaw=0.0)),))
