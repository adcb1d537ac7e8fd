"""Reading and writing scene files (YAML), with validation.

A scene file is checked in two passes. First its structure against the JSON Schema that
ships with the package (``scene.schema.json``, printed by ``cildrive scene schema``); then
its meaning: unique ids, references to nodes that exist, road ends that meet their nodes,
polygons that are valid, start poses on the drivable area. Any problem raises one
:class:`~cildrive.core.errors.SceneError` naming the file, the key path (``roads[2].width``)
and the reason; a scene is either loaded whole or not at all.

The format is described for users in ``docs/scenes.md``.
"""

from __future__ import annotations

import json
import math
import os
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import shapely
import yaml
from shapely.geometry import Point, Polygon

from cildrive.core.errors import SceneError
from cildrive.core.io import write_text_atomic
from cildrive.sim.builtin import BUILTIN_SCENES
from cildrive.sim.scene import (
    DEFAULT_COLOUR,
    DEFAULT_HEIGHT_M,
    DEFAULT_SHAPE,
    ArcSegment,
    AreaEdits,
    Ground,
    GroundMaterial,
    Intersection,
    LineSegment,
    Marking,
    MarkingKind,
    Node,
    Obstacle,
    ObstacleKind,
    ObstacleShape,
    Pose2D,
    Road,
    Scene,
    StartPose,
    rectangle,
    segments_end,
    transform_points,
)

FORMAT_NAME = "cildrive-scene"
ENDPOINT_TOLERANCE_M = 0.05  # how far a road's geometry may end from its node

NAMED_COLOURS: dict[str, tuple[float, float, float]] = {
    "white": (0.92, 0.92, 0.88),
    "yellow": (0.95, 0.8, 0.1),
    "red": (0.7, 0.08, 0.06),
    "blue": (0.1, 0.2, 0.65),
    "green": (0.1, 0.5, 0.15),
    "grey": (0.5, 0.5, 0.5),
    "gray": (0.5, 0.5, 0.5),
    "black": (0.05, 0.05, 0.05),
    "orange": (0.95, 0.4, 0.05),
    "silver": (0.72, 0.73, 0.75),
    "brown": (0.4, 0.25, 0.12),
}


@cache
def scene_schema() -> dict[str, Any]:
    """The JSON Schema of scene files, as shipped with the package."""
    text = resources.files("cildrive.sim").joinpath("scene.schema.json").read_text()
    return json.loads(text)


# ------------------------------------------------------------------------------ loading
def load_scene(source: str | os.PathLike[str]) -> Scene:
    """A scene from a built-in name (``narrow_track``, ``parking_lot``) or a YAML file path."""
    text = os.fspath(source)
    if text in BUILTIN_SCENES:
        return BUILTIN_SCENES[text]()
    path = Path(text)
    if not path.exists():
        names = ", ".join(sorted(BUILTIN_SCENES))
        raise SceneError(f"no such file, and not a built-in scene (built-in: {names})", file=text)
    if path.is_dir():
        raise SceneError("is a directory, expected a scene YAML file", file=text)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SceneError(f"not valid YAML{where}: {problem}", file=text) from None
    except (UnicodeDecodeError, OSError) as exc:
        raise SceneError(f"cannot read: {exc}", file=text) from None
    return scene_from_dict(raw, file=text)


def _key_path(parts: Any) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


def _schema_error_reason(err: jsonschema.ValidationError) -> str:
    if (err.absolute_path and err.absolute_path[-1] == "colour") or (
        len(err.absolute_path) > 1 and err.absolute_path[-2] == "colour"
    ):
        return (f"a colour is [r, g, b] in 0..1, '#rrggbb' or one of "
                f"{', '.join(sorted(NAMED_COLOURS))}; got {json.dumps(err.instance)}")
    if err.validator == "oneOf" and err.path and "from" in (err.instance or {}):
        return "a road needs either 'polyline', or 'segments' together with 'heading'"
    if err.validator == "oneOf" and isinstance(err.instance, dict) and "node" in err.instance:
        return "an intersection needs either 'polygon', or 'size' (with an optional 'yaw')"
    if err.validator == "oneOf" and isinstance(err.instance, dict):
        return f"must be one of the documented forms, got {json.dumps(err.instance)[:80]}"
    if err.validator == "not" and not isinstance(err.instance, dict):
        return f"must not be {json.dumps(err.instance)}"
    if err.validator == "additionalProperties":
        return err.message.replace("Additional properties are not allowed", "unknown key")
    if err.validator == "const" and err.path and err.path[-1] == "format":
        return f"must be '{FORMAT_NAME}' (is this a cildrive scene file?)"
    return err.message


def scene_from_dict(raw: Any, *, file: str | None = None) -> Scene:
    """Validate a parsed scene document and build the :class:`Scene`."""
    if not isinstance(raw, dict):
        raise SceneError("the document must be a mapping of scene keys", file=file)
    validator = jsonschema.Draft202012Validator(scene_schema())
    errors = sorted(validator.iter_errors(raw), key=lambda e: (list(e.path), e.validator))
    if errors:
        err = jsonschema.exceptions.best_match(errors)
        reason = _schema_error_reason(err)
        path = list(err.absolute_path)
        if len(path) > 1 and path[-2] == "colour":
            path = path[:-1]
        raise SceneError(reason, file=file, key=_key_path(path))
    return _Builder(raw, file).build()


def _colour(value: Any, default: tuple[float, float, float]) -> tuple[float, float, float]:
    if value is None:
        return default
    if isinstance(value, str):
        if value.startswith("#"):
            return tuple(int(value[i : i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]
        return NAMED_COLOURS[value]
    return (float(value[0]), float(value[1]), float(value[2]))


class _Builder:
    """Turns a schema-valid document into a Scene, checking what a schema cannot."""

    def __init__(self, raw: dict[str, Any], file: str | None):
        self.raw, self.file = raw, file

    def fail(self, key: str, reason: str) -> SceneError:
        return SceneError(reason, file=self.file, key=key)

    def unique(self, section: str, items: list[dict[str, Any]]) -> None:
        seen: dict[str, int] = {}
        for i, item in enumerate(items):
            if "id" not in item:
                continue
            if item["id"] in seen:
                raise self.fail(
                    f"{section}[{i}].id",
                    f"duplicate id {item['id']!r} (first used at {section}[{seen[item['id']]}])",
                )
            seen[item["id"]] = i

    def polygon(self, key: str, pts: list[list[float]]) -> tuple[tuple[float, float], ...]:
        poly = Polygon(pts)
        if not poly.is_valid or poly.area <= 0.0:
            why = shapely.is_valid_reason(poly)
            raise self.fail(key, f"not a valid polygon ({why}, area {poly.area:.3g} m^2)")
        return tuple((float(x), float(y)) for x, y in pts)

    def build(self) -> Scene:
        raw = self.raw
        for section in ("nodes", "roads", "intersections", "obstacles", "starts"):
            self.unique(section, raw.get(section, []))
        nodes = tuple(
            Node(id=n["id"], x=float(n["xy"][0]), y=float(n["xy"][1])) for n in raw["nodes"]
        )
        node_by_id = {n.id: n for n in nodes}
        roads = tuple(self.road(i, r, node_by_id) for i, r in enumerate(raw["roads"]))
        used = {r.start for r in roads} | {r.end for r in roads}
        for i, n in enumerate(nodes):
            if n.id not in used:
                raise self.fail(f"nodes[{i}]", f"node {n.id!r} is not the end of any road")
        intersections = tuple(
            self.intersection(i, z, node_by_id) for i, z in enumerate(raw.get("intersections", []))
        )
        obstacles = tuple(self.obstacle(i, o) for i, o in enumerate(raw.get("obstacles", [])))
        seen_obstacle_ids = {o.id for o in obstacles}
        if len(seen_obstacle_ids) != len(obstacles):
            raise self.fail("obstacles", "obstacle ids (given or automatic) must be unique")
        starts = tuple(
            StartPose(id=s["id"], pose=Pose2D(x=s["pose"][0], y=s["pose"][1], yaw=s["pose"][2]))
            for s in raw.get("starts", [])
        )
        markings = tuple(
            Marking(
                kind=MarkingKind(m["kind"]),
                points=tuple((float(x), float(y)) for x, y in m["polyline"]),
                width_m=float(m.get("width", 0.12)),
                colour=_colour(m.get("colour"), NAMED_COLOURS["white"]),
                dash_m=tuple(float(v) for v in m["dash"]) if "dash" in m else None,  # type: ignore[arg-type]
            )
            for m in raw.get("markings", [])
        )
        g = raw.get("ground", {})
        ground = Ground(
            offroad=GroundMaterial(g.get("offroad", "grass")),
            patches=tuple(
                (GroundMaterial(p["material"]), self.polygon(f"ground.patches[{i}].polygon",
                                                             p["polygon"]))
                for i, p in enumerate(g.get("patches", []))
            ),
        )
        a = raw.get("area", {})
        area = AreaEdits(
            add=tuple(self.polygon(f"area.add[{i}]", p) for i, p in enumerate(a.get("add", []))),
            subtract=tuple(
                self.polygon(f"area.subtract[{i}]", p) for i, p in enumerate(a.get("subtract", []))
            ),
        )
        scene = Scene(
            name=raw["name"], description=raw.get("description", ""), nodes=nodes, roads=roads,
            intersections=intersections, obstacles=obstacles, starts=starts, markings=markings,
            ground=ground, area=area,
        )
        self.check_area(scene)
        return scene

    def road(self, i: int, r: dict[str, Any], nodes: dict[str, Node]) -> Road:
        key = f"roads[{i}]"
        for end in ("from", "to"):
            if r[end] not in nodes:
                raise self.fail(f"{key}.{end}", f"unknown node {r[end]!r}")
        a, b = nodes[r["from"]], nodes[r["to"]]
        if a.id == b.id and "polyline" in r:
            raise self.fail(key, "a polyline road cannot start and end at the same node")
        if "polyline" in r:
            pts = tuple((float(x), float(y)) for x, y in r["polyline"])
            for end, node, idx in (("start", a, 0), ("end", b, -1)):
                d = math.dist(pts[idx], (node.x, node.y))
                if d > ENDPOINT_TOLERANCE_M:
                    raise self.fail(
                        f"{key}.polyline[{idx if idx == 0 else len(pts) - 1}]",
                        f"the {end} point is {d:.3f} m from node {node.id!r} "
                        f"(at most {ENDPOINT_TOLERANCE_M} m)",
                    )
            for j in range(1, len(pts)):
                if math.dist(pts[j - 1], pts[j]) < 1e-6:
                    raise self.fail(f"{key}.polyline[{j}]", "repeats the previous point")
            road = Road(id=r["id"], start=a.id, end=b.id, width_m=float(r["width"]), points=pts,
                        material=GroundMaterial(r.get("material", "asphalt")))
        else:
            segs = tuple(
                LineSegment(length_m=float(s["line"])) if "line" in s
                else ArcSegment(radius_m=float(s["arc"]["radius"]),
                                angle_rad=float(s["arc"]["angle"]))
                for s in r["segments"]
            )
            ex, ey, _ = segments_end((a.x, a.y), float(r["heading"]), segs)
            d = math.dist((ex, ey), (b.x, b.y))
            if d > ENDPOINT_TOLERANCE_M:
                raise self.fail(
                    f"{key}.segments",
                    f"the segments end at ({ex:.3f}, {ey:.3f}), {d:.3f} m from node {b.id!r} at "
                    f"({b.x:.3f}, {b.y:.3f}) (at most {ENDPOINT_TOLERANCE_M} m)",
                )
            road = Road(id=r["id"], start=a.id, end=b.id, width_m=float(r["width"]),
                        segments=segs, heading_rad=float(r["heading"]),
                        material=GroundMaterial(r.get("material", "asphalt")))
        return road

    def intersection(self, i: int, z: dict[str, Any], nodes: dict[str, Node]) -> Intersection:
        key = f"intersections[{i}]"
        if z["node"] not in nodes:
            raise self.fail(f"{key}.node", f"unknown node {z['node']!r}")
        n = nodes[z["node"]]
        if "polygon" in z:
            poly = self.polygon(f"{key}.polygon", z["polygon"])
        else:
            corners = transform_points(rectangle(*z["size"]), n.x, n.y, float(z.get("yaw", 0.0)))
            poly = tuple((float(x), float(y)) for x, y in corners)
        if not Polygon(poly).covers(Point(n.x, n.y)):
            raise self.fail(key, f"the zone does not contain its node {n.id!r}")
        return Intersection(id=z["id"], node=n.id, polygon=poly)

    def obstacle(self, i: int, o: dict[str, Any]) -> Obstacle:
        kind = ObstacleKind(o["kind"])
        x, y, yaw = (float(v) for v in o["pose"])
        return Obstacle(
            id=o.get("id", f"{kind.value}_{i}"),
            kind=kind,
            pose=Pose2D(x=x, y=y, yaw=yaw),
            length_m=float(o["size"][0]),
            width_m=float(o["size"][1]),
            height_m=float(o.get("height", DEFAULT_HEIGHT_M[kind])),
            colour=_colour(o.get("colour"), DEFAULT_COLOUR[kind]),
            shape=ObstacleShape(o.get("shape", DEFAULT_SHAPE[kind].value)),
        )

    def check_area(self, scene: Scene) -> None:
        area = scene.drivable
        if area.is_empty or area.area <= 0.0:
            raise self.fail("area", "the drivable area is empty")
        for i, s in enumerate(scene.starts):
            if not area.covers(Point(s.pose.x, s.pose.y)):
                raise self.fail(
                    f"starts[{i}].pose",
                    f"start {s.id!r} at ({s.pose.x:.2f}, {s.pose.y:.2f}) is off the drivable area",
                )


# ------------------------------------------------------------------------------ writing
def _num(v: float) -> float | int:
    # Floats are written in full (repr), so that a written scene reads back bit for bit.
    r = float(v)
    return int(r) if r.is_integer() and abs(r) < 1e12 else r


def _pt(p: tuple[float, float]) -> list[float | int]:
    return [_num(p[0]), _num(p[1])]


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as a document that :func:`scene_from_dict` reads back to an equal scene."""
    roads = []
    for r in scene.roads:
        d: dict[str, Any] = {"id": r.id, "from": r.start, "to": r.end, "width": _num(r.width_m)}
        if r.material is not GroundMaterial.ASPHALT:
            d["material"] = r.material.value
        if r.points:
            d["polyline"] = [_pt(p) for p in r.points]
        else:
            d["heading"] = _num(r.heading_rad or 0.0)
            d["segments"] = [
                {"line": _num(s.length_m)} if isinstance(s, LineSegment)
                else {"arc": {"radius": _num(s.radius_m), "angle": _num(s.angle_rad)}}
                for s in r.segments
            ]
        roads.append(d)
    doc: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": 1,
        "name": scene.name,
        "description": scene.description,
        "nodes": [{"id": n.id, "xy": [_num(n.x), _num(n.y)]} for n in scene.nodes],
        "roads": roads,
        "intersections": [
            {"id": z.id, "node": z.node, "polygon": [_pt(p) for p in z.polygon]}
            for z in scene.intersections
        ],
        "obstacles": [
            {
                "id": o.id, "kind": o.kind.value,
                "pose": [_num(o.pose.x), _num(o.pose.y), _num(o.pose.yaw)],
                "size": [_num(o.length_m), _num(o.width_m)], "height": _num(o.height_m),
                "colour": [_num(c) for c in o.colour], "shape": o.shape.value,
            }
            for o in scene.obstacles
        ],
        "starts": [
            {"id": s.id, "pose": [_num(s.pose.x), _num(s.pose.y), _num(s.pose.yaw)]}
            for s in scene.starts
        ],
        "markings": [
            {
                "kind": m.kind.value, "polyline": [_pt(p) for p in m.points],
                "width": _num(m.width_m), "colour": [_num(c) for c in m.colour],
                **({"dash": [_num(v) for v in m.dash_m]} if m.dash_m else {}),
            }
            for m in scene.markings
        ],
        "ground": {
            "offroad": scene.ground.offroad.value,
            "patches": [
                {"material": mat.value, "polygon": [_pt(p) for p in poly]}
                for mat, poly in scene.ground.patches
            ],
        },
        "area": {
            "add": [[_pt(p) for p in poly] for poly in scene.area.add],
            "subtract": [[_pt(p) for p in poly] for poly in scene.area.subtract],
        },
    }
    return doc


def scene_to_yaml(scene: Scene) -> str:
    """The scene as YAML text, in the documented format."""
    header = (
        f"# cildrive scene file (format version 1): {scene.name}\n"
        "# Units: metres and radians; x east, y north. Format: docs/scenes.md\n"
    )
    body = yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None,
                          width=100)
    return header + body


def dump_scene(scene: Scene, path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write the scene as YAML, atomically; refuses to overwrite unless ``force``."""
    out = Path(path)
    if out.exists() and not force:
        raise SceneError("exists; pass --force to overwrite it", file=str(out))
    text = scene_to_yaml(scene)
    scene_from_dict(yaml.safe_load(text), file=str(out))  # never write what we cannot read
    write_text_atomic(out, text)
    return out
