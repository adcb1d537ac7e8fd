"""Reading and writing scene files (YAML), with validation.

A scene file is checked in two passes. First its structure against the JSON Schema that
ships with the package (``scene.schema.json``, printed by ``cildrive scene schema``); then
its meaning: unique ids, references to nodes that exist, road ends that meet their nodes,
polygons that are valid, start poses on the drivable area. Every number must be finite and
within the bounds the schema gives (coordinates within 10 km of the origin, obstacles at
most 200 m, ...), and the roads, like the markings, may add up to at most
:data:`MAX_TOTAL_LENGTH_M`: a scene that would make the simulator, the expert or the
renderer allocate without bound is refused here, where the file and key are known. The
YAML itself is read by the bounded loader of :mod:`cildrive.core.yaml_io`. Any problem
raises one :class:`~cildrive.core.errors.SceneError` naming the file, the key path
(``roads[2].width``) and the reason, quoting at most a short excerpt of a value; a scene is
either loaded whole or not at all.

The format is described for users in ``docs/scenes.md``.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, cast

import jsonschema
import shapely
import yaml
from shapely.errors import GEOSException
from shapely.geometry import Point, Polygon

from cildrive.core.checks import is_number
from cildrive.core.errors import SceneError
from cildrive.core.io import write_text_atomic
from cildrive.core.yaml_io import EXCERPT_CHARS, YamlError, excerpt, parse_yaml, read_yaml
from cildrive.sim.builtin import BUILTIN_SCENES
from cildrive.sim.generator import is_generated_spec, parse_spec
from cildrive.sim.scene import (
    DEFAULT_AGENT_COLOUR,
    DEFAULT_AGENT_HEIGHT_M,
    DEFAULT_AGENT_SIZE_M,
    DEFAULT_AGENT_SPEED_MPS,
    DEFAULT_COLOUR,
    DEFAULT_HEIGHT_M,
    DEFAULT_SHAPE,
    Agent,
    AgentKind,
    AgentRepeat,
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
MAX_TOTAL_LENGTH_M = 100_000.0  # the roads' centerlines together, and the markings [m]
MAX_AGENT_PATHS_M = 10_000.0  # all agents' paths together [m]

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


def _finite_number(checker: Any, instance: Any) -> bool:
    # YAML reads .nan and .inf as floats, which JSON Schema's "number" accepts; here a
    # number is finite (and a bool is none), so NaN fails "type" at its key path.
    return is_number(instance)


@cache
def _validator() -> Any:
    base = jsonschema.Draft202012Validator
    cls = jsonschema.validators.extend(
        base, type_checker=base.TYPE_CHECKER.redefine("number", _finite_number))
    return cls(_inline_refs(scene_schema()))


def _inline_refs(schema: dict[str, Any]) -> dict[str, Any]:
    """The schema with each local ``{"$ref": "#/$defs/X", ...}`` replaced by X's keywords
    merged with the others there (where no keyword is in both): the same checks and error
    paths, without a reference lookup for every coordinate of every polyline (which made
    validation a third of the time a large scene takes to load)."""
    defs = schema.get("$defs", {})

    def walk(node: Any) -> Any:
        if isinstance(node, list):
            return [walk(v) for v in node]
        if not isinstance(node, dict):
            return node
        out = {k: walk(v) for k, v in node.items()}
        ref = out.get("$ref")
        if isinstance(ref, str) and ref.startswith("#/$defs/") and ref[8:] in defs:
            target = walk(defs[ref[8:]])
            rest = {k: v for k, v in out.items() if k != "$ref"}
            if not set(rest) & set(target):
                return {**target, **rest}
        return out

    return cast("dict[str, Any]", walk(schema))


# ------------------------------------------------------------------------------ loading
def load_scene(source: str | os.PathLike[str], *, need_starts: bool = False) -> Scene:
    """A scene from a built-in name (``narrow_track``, ``parking_lot``), a generated-scene
    spec (``generated:KIND:SEED[:any-materials]``, :mod:`cildrive.sim.generator`) or a
    YAML file path.

    With ``need_starts`` (for a command that drives in it), a scene without start poses
    is refused too.
    """
    text = os.fspath(source)
    if text in BUILTIN_SCENES:
        scene = BUILTIN_SCENES[text]()
    elif is_generated_spec(text) and not Path(text).exists():
        scene = parse_spec(text).build()
    else:
        path = Path(text)
        if not path.exists():
            names = ", ".join(sorted(BUILTIN_SCENES))
            raise SceneError(f"no such file, and not a built-in scene (built-in: {names})",
                             file=text)
        if path.is_dir():
            raise SceneError("is a directory, expected a scene YAML file", file=text)
        try:
            raw = read_yaml(path)  # bounded: size, values (aliases expanded) and depth
        except YamlError as exc:
            raise SceneError(exc.reason, file=text) from None
        scene = scene_from_dict(raw, file=text)
    if need_starts:
        require_starts(scene, file=text)
    return scene


def scene_from_yaml(text: str, *, file: str | None = None) -> Scene:
    """A scene from YAML text (e.g. one embedded in a dataset), read by the bounded loader."""
    try:
        raw = parse_yaml(text)
    except YamlError as exc:
        raise SceneError(exc.reason, file=file) from None
    return scene_from_dict(raw, file=file)


def require_starts(scene: Scene, *, file: str | None = None) -> None:
    """SceneError (naming ``file``) unless ``scene`` has a start pose: for what drives in it."""
    try:
        scene.start()
    except SceneError as exc:
        raise SceneError(exc.reason, file=file, key=exc.key) from None


def _key_path(parts: Any) -> str:
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


_RANGE_KEYWORDS = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")


def _bounds_text(schema: dict[str, Any]) -> str:
    """`` in [0.05, 200] m`` for a number schema: its bounds and its unit."""
    def g(v: float) -> str:
        return f"{v:.6g}"
    lo_closed, lo_open = schema.get("minimum"), schema.get("exclusiveMinimum")
    hi_closed, hi_open = schema.get("maximum"), schema.get("exclusiveMaximum")
    lo, hi = (lo_closed if lo_open is None else lo_open), (hi_closed if hi_open is None
                                                            else hi_open)
    if lo is not None and hi is not None:
        text = f" in {'(' if lo_open is not None else '['}{g(lo)}, {g(hi)}" \
               f"{')' if hi_open is not None else ']'}"
    elif lo is not None:
        text = f" {'>' if lo_open is not None else '>='} {g(lo)}"
    elif hi is not None:
        text = f" {'<' if hi_open is not None else '<='} {g(hi)}"
    else:
        text = ""
    desc = schema.get("description", "")
    if text and desc.startswith("[") and "]" in desc:  # the unit, e.g. "[m]" or "[rad]"
        text += " " + desc[1 : desc.index("]")]
    return text


def _cap(text: str, instance: Any) -> str:
    """A schema message with the value it quotes cut to an excerpt."""
    if len(text) <= 3 * EXCERPT_CHARS:
        return text
    r = repr(instance)  # no larger than the message that already holds it
    if text.startswith(r):
        text = excerpt(instance) + text[len(r):]
    return text if len(text) <= 3 * EXCERPT_CHARS else text[: 3 * EXCERPT_CHARS - 3] + "..."


def _schema_error_reason(err: jsonschema.ValidationError) -> str:
    inst, schema = err.instance, err.schema if isinstance(err.schema, dict) else {}
    if (err.absolute_path and err.absolute_path[-1] == "colour") or (
        len(err.absolute_path) > 1 and err.absolute_path[-2] == "colour"
    ):
        return (f"a colour is [r, g, b] in 0..1, '#rrggbb' or one of "
                f"{', '.join(sorted(NAMED_COLOURS))}; got {excerpt(inst)}")
    number = isinstance(inst, int | float) and not isinstance(inst, bool)
    if err.validator in _RANGE_KEYWORDS or (err.validator == "type" and number):
        return f"must be a finite number{_bounds_text(schema)}, got {excerpt(inst)}"
    if err.validator == "type" and isinstance(inst, str) and schema.get("type") == "number":
        try:
            float(inst)
        except ValueError:
            pass
        else:  # YAML 1.1 reads 1e6 (no dot, unsigned exponent) as text
            return (f"{excerpt(inst)} is not of type 'number' (YAML reads it as text; "
                    f"write it like 1.0e+6)")
    if err.validator == "maxItems" and isinstance(inst, list) and len(inst) > 3:
        return f"has {len(inst)} entries, at most {err.validator_value} are allowed"
    if err.validator == "oneOf" and err.path and isinstance(inst, dict) and "from" in inst:
        return "a road needs either 'polyline', or 'segments' together with 'heading'"
    if err.validator == "oneOf" and isinstance(inst, dict) and "node" in inst:
        return "an intersection needs either 'polygon', or 'size' (with an optional 'yaw')"
    if err.validator == "oneOf" and isinstance(inst, dict):
        return f"must be one of the documented forms, got {excerpt(inst)}"
    if err.validator == "not" and not isinstance(inst, dict):
        return f"must not be {excerpt(inst)}"
    if err.validator == "additionalProperties" and isinstance(inst, dict):
        known = schema.get("properties", {})
        extras = sorted((k for k in inst if k not in known), key=str)
        names = ", ".join(excerpt(k) for k in extras[:5]) + (", ..." if len(extras) > 5 else "")
        return f"unknown key ({names} {'was' if len(extras) == 1 else 'were'} unexpected)"
    if err.validator == "const" and err.path and err.path[-1] == "format":
        return f"must be '{FORMAT_NAME}' (is this a cildrive scene file?)"
    return _cap(err.message, inst)


_by_relevance = jsonschema.exceptions.by_relevance()


def _relevance(err: jsonschema.ValidationError) -> tuple[Any, ...]:
    # jsonschema's order without its tie-break on the key path, which prefers the last of
    # sibling errors: of equally relevant errors the first (in key order) is reported.
    r = _by_relevance(err)
    return (r[0], *r[2:])


def scene_from_dict(raw: Any, *, file: str | None = None) -> Scene:
    """Validate a parsed scene document and build the :class:`Scene`."""
    if not isinstance(raw, dict):
        raise SceneError("the document must be a mapping of scene keys", file=file)
    # Sorted by key path (ints before strings where a malformed document mixes them).
    errors = sorted(_validator().iter_errors(raw), key=lambda e: (
        [(isinstance(p, str), p if isinstance(p, str | int) else str(p)) for p in e.path],
        str(e.validator)))
    if errors:
        err = jsonschema.exceptions.best_match(errors, key=_relevance)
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
        for section in ("nodes", "roads", "intersections", "obstacles", "agents", "starts"):
            self.unique(section, raw.get(section, []))
        nodes = tuple(
            Node(id=n["id"], x=float(n["xy"][0]), y=float(n["xy"][1])) for n in raw["nodes"]
        )
        node_by_id = {n.id: n for n in nodes}
        roads = tuple(self.road(i, r, node_by_id) for i, r in enumerate(raw["roads"]))
        self.total_length("roads", [r.points or None for r in roads],
                          [sum(s.length_m for s in r.segments) for r in roads])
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
        agents = tuple(self.agent(i, a) for i, a in enumerate(raw.get("agents", [])))
        walked = 0.0
        for i, agent in enumerate(agents):  # each path is sampled every 5 cm to time it
            walked += sum(math.dist(p, q) for p, q in itertools.pairwise(agent.path))
            if walked > MAX_AGENT_PATHS_M:
                raise self.fail(f"agents[{i}].path", f"the agents' paths add up to more than "
                                f"{MAX_AGENT_PATHS_M:g} m here, the most a scene may have")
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
        self.total_length("markings", [m.points for m in markings], [0.0] * len(markings))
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
            ground=ground, area=area, agents=agents,
        )
        try:
            self.check_area(scene)
        except GEOSException as exc:  # a safety net: finite, bounded input should not
            raise self.fail("area", f"the drivable area cannot be computed ({exc})") from None
        return scene

    def total_length(self, section: str, polylines: list[Any], lengths: list[float]) -> None:
        """SceneError once the section's lines add up to more than MAX_TOTAL_LENGTH_M: the
        simulator samples every road every 0.25 m, the renderer cuts markings into dashes."""
        total = 0.0
        for i, (pts, length) in enumerate(zip(polylines, lengths, strict=True)):
            total += length + (sum(math.dist(a, b) for a, b in itertools.pairwise(pts))
                               if pts else 0.0)
            if total > MAX_TOTAL_LENGTH_M:
                raise self.fail(f"{section}[{i}]", f"the {section} add up to more than "
                                f"{MAX_TOTAL_LENGTH_M:g} m here, the most a scene may have")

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

    def agent(self, i: int, a: dict[str, Any]) -> Agent:
        kind = AgentKind(a["kind"])
        key = f"agents[{i}]"
        path = tuple((float(x), float(y)) for x, y in a["path"])
        for j, (p, q) in enumerate(itertools.pairwise(path)):
            if math.dist(p, q) < 0.01:
                raise self.fail(f"{key}.path[{j + 1}]", "repeats the point before it (points "
                                "must be at least 0.01 m apart)")
        speed = a.get("speed", DEFAULT_AGENT_SPEED_MPS[kind])
        speeds = (float(speed),) if isinstance(speed, int | float) else tuple(map(float, speed))
        if len(speeds) not in (1, len(path)):
            raise self.fail(f"{key}.speed", f"gives {len(speeds)} speeds for {len(path)} path "
                            "points: give one number, or one speed per point")
        start = a.get("start", {})
        length, width = a.get("size", DEFAULT_AGENT_SIZE_M[kind])
        return Agent(
            id=a["id"], kind=kind, path=path, speeds_mps=speeds,
            start_after_s=float(start.get("time", 0.0)),
            start_within_m=float(start["ego_within"]) if "ego_within" in start else None,
            repeat=AgentRepeat(a.get("repeat", "once")), reverse=bool(a.get("reverse", False)),
            length_m=float(length), width_m=float(width),
            height_m=float(a.get("height", DEFAULT_AGENT_HEIGHT_M[kind])),
            colour=_colour(a.get("colour"), DEFAULT_AGENT_COLOUR[kind]),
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
    if scene.agents:  # only where there are any: older scenes keep their bytes and digests
        doc["agents"] = [_agent_dict(a) for a in scene.agents]
    return doc


def _agent_dict(a: Agent) -> dict[str, Any]:
    start: dict[str, Any] = {"time": _num(a.start_after_s)}
    if a.start_within_m is not None:
        start["ego_within"] = _num(a.start_within_m)
    speeds = [_num(v) for v in a.speeds_mps]
    return {
        "id": a.id, "kind": a.kind.value, "path": [_pt(p) for p in a.path],
        "speed": speeds[0] if len(speeds) == 1 else speeds, "start": start,
        "repeat": a.repeat.value, "reverse": a.reverse,
        "size": [_num(a.length_m), _num(a.width_m)], "height": _num(a.height_m),
        "colour": [_num(c) for c in a.colour],
    }


def scene_to_yaml(scene: Scene) -> str:
    """The scene as YAML text, in the documented format."""
    header = (
        f"# cildrive scene file (format version 1): {scene.name}\n"
        "# Units: metres and radians; x east, y north. Format: docs/scenes.md\n"
    )
    body = yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None,
                          width=100)
    return header + body


def scene_text_digest(text: str) -> str:
    """The SHA-256 (hex) of a scene's YAML text as UTF-8: what a dataset stores per scene."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def scene_digest(scene: Scene) -> str:
    """The content hash of a scene: :func:`scene_text_digest` of :func:`scene_to_yaml`.

    The dataset writer stores this for every scene it records in; evaluation recomputes
    it from the scene it drives, so equal digests mean the same scene content (a scene
    loaded from its name, from a dumped file or from a dataset hashes alike).
    """
    return scene_text_digest(scene_to_yaml(scene))


def dump_scene(scene: Scene, path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write the scene as YAML, atomically; refuses to overwrite unless ``force``."""
    out = Path(path)
    if out.exists() and not force:
        raise SceneError("exists; pass --force to overwrite it", file=str(out))
    text = scene_to_yaml(scene)
    scene_from_yaml(text, file=str(out))  # never write what we cannot read
    write_text_atomic(out, text)
    return out
