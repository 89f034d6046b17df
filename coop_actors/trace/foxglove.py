"""Foxglove's ``foxglove.SceneUpdate`` JSON schema (by hand, after the published one) and scenes of world frames."""

from __future__ import annotations

import math
from typing import Any

from protocol.messages import BodyPose, ObjectPose, WorldFrame

__all__ = ["SCENE_SCHEMA_NAME", "SCENE_UPDATE_SCHEMA", "SceneBuilder", "outline"]

SCENE_SCHEMA_NAME = "foxglove.SceneUpdate"

# ----------------------------------------------------------------- the schema
# Written after foxglove-sdk's schemas/jsonschema/SceneUpdate.json: same titles, types, enums and required
# lists; descriptions and the optional provenance fields (message_id, lineage) are left out.

JsonObj = dict[str, Any]


def _obj(title: str, props: JsonObj, required: list[str] | None = None) -> JsonObj:
    out: JsonObj = {"title": title, "type": "object", "properties": props}
    out["required"] = list(props) if required is None else required
    return out


def _num() -> JsonObj:
    return {"type": "number"}


def _vec3() -> JsonObj:
    return _obj("foxglove.Vector3", {"x": _num(), "y": _num(), "z": _num()})


def _point3() -> JsonObj:
    return _obj("foxglove.Point3", {"x": _num(), "y": _num(), "z": _num()})


def _quat() -> JsonObj:
    return _obj("foxglove.Quaternion", {"x": _num(), "y": _num(), "z": _num(), "w": _num()})


def _pose() -> JsonObj:
    return _obj("foxglove.Pose", {"position": _vec3(), "orientation": _quat()})


def _color() -> JsonObj:
    return _obj("foxglove.Color", {"r": _num(), "g": _num(), "b": _num(), "a": _num()})


def _time() -> JsonObj:
    nsec = {"type": "integer", "minimum": 0, "maximum": 999999999}
    return {"type": "object", "title": "time", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": nsec}}


def _duration() -> JsonObj:
    nsec = {"type": "integer", "minimum": 0, "maximum": 999999999}
    return {"type": "object", "title": "duration", "properties": {"sec": {"type": "integer"}, "nsec": nsec}}


def _array(items: JsonObj) -> JsonObj:
    return {"type": "array", "items": items}


def _indices() -> JsonObj:
    return _array({"type": "integer", "minimum": 0})


def _enum(title: str, values: list[tuple[str, int]]) -> JsonObj:
    return {"title": title, "oneOf": [{"title": name, "const": value} for name, value in values]}


def _scene_update_schema() -> JsonObj:
    arrow = _obj(
        "foxglove.ArrowPrimitive",
        {
            "pose": _pose(),
            "shaft_length": _num(),
            "shaft_diameter": _num(),
            "head_length": _num(),
            "head_diameter": _num(),
            "color": _color(),
        },
    )
    cube = _obj("foxglove.CubePrimitive", {"pose": _pose(), "size": _vec3(), "color": _color()})
    sphere = _obj("foxglove.SpherePrimitive", {"pose": _pose(), "size": _vec3(), "color": _color()})
    cylinder = _obj(
        "foxglove.CylinderPrimitive",
        {
            "pose": _pose(),
            "size": _vec3(),
            "bottom_scale": _num(),
            "top_scale": _num(),
            "color": _color(),
        },
    )
    line_type = _enum("foxglove.LineType", [("LINE_STRIP", 0), ("LINE_LOOP", 1), ("LINE_LIST", 2)])
    line = _obj(
        "foxglove.LinePrimitive",
        {
            "type": line_type,
            "pose": _pose(),
            "thickness": _num(),
            "scale_invariant": {"type": "boolean"},
            "points": _array(_point3()),
            "color": _color(),
            "colors": _array(_color()),
            "indices": _indices(),
        },
    )
    triangles = _obj(
        "foxglove.TriangleListPrimitive",
        {
            "pose": _pose(),
            "points": _array(_point3()),
            "color": _color(),
            "colors": _array(_color()),
            "indices": _indices(),
        },
    )
    text = _obj(
        "foxglove.TextPrimitive",
        {
            "pose": _pose(),
            "billboard": {"type": "boolean"},
            "font_size": _num(),
            "scale_invariant": {"type": "boolean"},
            "color": _color(),
            "text": {"type": "string"},
        },
    )
    model = _obj(
        "foxglove.ModelPrimitive",
        {
            "pose": _pose(),
            "scale": _vec3(),
            "color": _color(),
            "override_color": {"type": "boolean"},
            "url": {"type": "string"},
            "media_type": {"type": "string"},
            "data": {"type": "string", "contentEncoding": "base64"},
        },
    )
    kv = _obj("foxglove.KeyValuePair", {"key": {"type": "string"}, "value": {"type": "string"}})
    entity = _obj(
        "foxglove.SceneEntity",
        {
            "timestamp": _time(),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": _duration(),
            "frame_locked": {"type": "boolean"},
            "metadata": _array(kv),
            "arrows": _array(arrow),
            "cubes": _array(cube),
            "spheres": _array(sphere),
            "cylinders": _array(cylinder),
            "lines": _array(line),
            "triangles": _array(triangles),
            "texts": _array(text),
            "models": _array(model),
        },
    )
    deletion_type = _enum("foxglove.SceneEntityDeletionType", [("MATCHING_ID", 0), ("ALL", 1)])
    deletion = _obj(
        "foxglove.SceneEntityDeletion",
        {
            "timestamp": _time(),
            "type": deletion_type,
            "id": {"type": "string"},
        },
    )
    schema = _obj("foxglove.SceneUpdate", {"deletions": _array(deletion), "entities": _array(entity)})
    schema["description"] = "An update to the entities displayed in a 3D scene"
    return schema


SCENE_UPDATE_SCHEMA: JsonObj = _scene_update_schema()

# ----------------------------------------------------------------- scenes

Color = dict[str, float]
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ZERO = {"sec": 0, "nsec": 0}
_AREA = {"r": 0.2, "g": 0.2, "b": 0.2, "a": 1.0}
_OBJECT = {"r": 0.35, "g": 0.35, "b": 0.4, "a": 0.6}
_HELD = {"r": 0.85, "g": 0.55, "b": 0.1, "a": 0.8}
_BODY = {
    "retriever": {"r": 0.1, "g": 0.35, "b": 0.8, "a": 0.9},
    "beacon": {"r": 0.1, "g": 0.6, "b": 0.3, "a": 0.9},
    "wanderer": {"r": 0.5, "g": 0.3, "b": 0.7, "a": 0.9},
}
_DEAD = {"r": 0.6, "g": 0.6, "b": 0.6, "a": 0.4}
_LINE = {"r": 0.0, "g": 0.0, "b": 0.0, "a": 1.0}
_ARM = {"r": 0.8, "g": 0.1, "b": 0.1, "a": 1.0}
_TEXT = {"r": 0.05, "g": 0.05, "b": 0.05, "a": 1.0}
CIRCLE_POINTS = 96
HEIGHT = 4.0  # bodies and objects are drawn as flat prisms; the 2D view looks down on them


def _pose_at(x: float, y: float, z: float = 0.0, heading_deg: float = 0.0) -> JsonObj:
    half = math.radians(heading_deg) / 2.0
    q = _IDENTITY if heading_deg == 0 else {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)}
    return {"position": {"x": float(x), "y": float(y), "z": z}, "orientation": q}


def _line(points: list[tuple[float, float]], color: Color, thickness: float = 1.5) -> JsonObj:
    return {
        "type": 0,
        "pose": _pose_at(0, 0),
        "thickness": thickness,
        "scale_invariant": True,
        "points": [{"x": float(x), "y": float(y), "z": HEIGHT / 2 + 0.1} for x, y in points],
        "color": color,
        "colors": [],
        "indices": [],
    }


def _text(x: float, y: float, text: str, size: float = 12.0) -> JsonObj:
    return {
        "pose": _pose_at(x, y, HEIGHT + 1),
        "billboard": True,
        "font_size": size,
        "scale_invariant": True,
        "color": _TEXT,
        "text": text,
    }


def _cylinder(x: float, y: float, radius: float, color: Color) -> JsonObj:
    d = 2.0 * radius
    return {
        "pose": _pose_at(x, y),
        "size": {"x": d, "y": d, "z": HEIGHT},
        "bottom_scale": 1.0,
        "top_scale": 1.0,
        "color": color,
    }


def outline(shape: str, size: float, x: float, y: float, heading: float) -> list[tuple[float, float]]:
    """Closed corner list of a block or triangle."""
    # The same corners world_service.geometry.vertices uses, without importing shapely into the recorder.
    angles: tuple[float, ...]
    if shape == "block":
        r, angles = size * math.sqrt(2.0), (45.0, 135.0, 225.0, 315.0)
    else:
        r, angles = size, (0.0, 120.0, 240.0)
    pts = [(x + r * math.cos(math.radians(heading + a)), y + r * math.sin(math.radians(heading + a))) for a in angles]
    return [*pts, pts[0]]


def _toward(x: float, y: float, deg: float, dist: float) -> tuple[float, float]:
    return x + dist * math.cos(math.radians(deg)), y + dist * math.sin(math.radians(deg))


class SceneBuilder:
    """Turns world frames into SceneUpdate messages; knows kinds and arm lengths from the scenario."""

    def __init__(self, kinds: dict[str, str] | None = None, arm_lengths: dict[str, float] | None = None) -> None:
        self.kinds = kinds or {}
        self.arm_lengths = arm_lengths or {}
        self._circle: tuple[int, JsonObj] | None = None

    def _area(self, radius: int) -> JsonObj:
        if self._circle is None or self._circle[0] != radius:
            step = 2 * math.pi / CIRCLE_POINTS
            pts = [(radius * math.cos(step * i), radius * math.sin(step * i)) for i in range(CIRCLE_POINTS + 1)]
            self._circle = (radius, _line(pts, _AREA, 2.0))
        return self._circle[1]

    def scene(self, frame: WorldFrame, time_ns: int) -> JsonObj:
        """The SceneUpdate for one frame: work area, objects with labels, creatures with heading and arm."""
        ts = {"sec": time_ns // 1_000_000_000, "nsec": time_ns % 1_000_000_000}
        entities = [self._entity(ts, "work_area", lines=[self._area(frame.radius)])]
        where = {o.name: (o.x, o.y) for o in frame.objects}
        entities.extend(self._object(ts, o) for o in frame.objects)
        entities.extend(self._body(ts, b, where) for b in frame.bodies)
        return {"deletions": [], "entities": entities}

    @staticmethod
    def _entity(ts: JsonObj, ident: str, **prims: list[JsonObj]) -> JsonObj:
        ent: JsonObj = {
            "timestamp": ts,
            "frame_id": "world",
            "id": ident,
            "lifetime": _ZERO,
            "frame_locked": False,
            "metadata": [],
            "arrows": [],
            "cubes": [],
            "spheres": [],
            "cylinders": [],
            "lines": [],
            "triangles": [],
            "texts": [],
            "models": [],
        }
        ent.update(prims)
        return ent

    def _object(self, ts: JsonObj, o: ObjectPose) -> JsonObj:
        color = _HELD if o.held_by else _OBJECT
        label = [_text(o.x, o.y + o.size + 8, o.name)]
        ident = f"object/{o.name}"
        if o.shape == "cylinder":
            return self._entity(ts, ident, cylinders=[_cylinder(o.x, o.y, o.size, color)], texts=label)
        if o.shape == "block":
            side = 2.0 * o.size
            cube = {
                "pose": _pose_at(o.x, o.y, 0.0, o.heading),
                "size": {"x": side, "y": side, "z": HEIGHT},
                "color": color,
            }
            return self._entity(ts, ident, cubes=[cube], texts=label)
        edge = _line(outline(o.shape, o.size, o.x, o.y, o.heading), color, 2.0)
        return self._entity(ts, ident, lines=[edge], texts=label)

    def _body(self, ts: JsonObj, b: BodyPose, where: dict[str, tuple[int, int]]) -> JsonObj:
        color = _BODY.get(self.kinds.get(b.name, ""), _BODY["retriever"]) if b.alive else _DEAD
        lines = [_line([(b.x, b.y), _toward(b.x, b.y, b.heading, 1.6 * b.radius)], _LINE)]
        if b.arm_extended:
            reach = b.radius + self.arm_lengths.get(b.name, 2.0 * b.radius)
            arm = [_toward(b.x, b.y, b.arm_direction, b.radius), _toward(b.x, b.y, b.arm_direction, reach)]
            lines.append(_line(arm, _ARM, 2.5))
        if b.holding and b.holding in where:
            lines.append(_line([(b.x, b.y), where[b.holding]], _HELD, 1.0))
        return self._entity(
            ts,
            f"creature/{b.name}",
            cylinders=[_cylinder(b.x, b.y, b.radius, color)],
            lines=lines,
            texts=[_text(b.x, b.y + b.radius + 8, b.name)],
        )
