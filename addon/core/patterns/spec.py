# SPDX-License-Identifier: GPL-3.0-or-later
"""The pattern spec (see the package docstring): its checks, the presets and loading."""

import json
import math
from pathlib import Path

import numpy as np

from ..params import Param

# the pattern groups' and scripts' one input besides UV and tangent (moving sine stripes)
TIME = Param("Time", 0.0, -1e6, 1e6, unit="s", description="Animation time of moving sine stripes")

PRESET_DIR = Path(__file__).resolve().parent.parent.parent / "presets" / "patterns"
KINDS = ("2d", "raytraced")
ORNAMENTS = ("hole_grid", "sine_stripe")
BODIES = ("sphere", "cylinder", "cone", "box", "rounded_box", "torus")
# The body types a node group can unroll (the others need OSL).
NODE_BODIES = ("sphere", "cylinder", "cone", "box")
MAX_BODIES = 64
MIN_VIEW_Z = 1e-4  # tangent-space view z is clamped to this (grazing views stay finite)
SHADOW_BIAS = 1e-5  # cell units: shadow rays start this far off the surface, along the normal
DEFAULT_MATERIAL = {"color": [0.8, 0.8, 0.8], "roughness": 0.4, "metallic": 0.0}

# name → (default, min, max, unit); None as default = required
_ORNAMENT_PARAMS = {
    "hole_grid": {"count": ([8.0, 8.0], 1.0, 1000.0, "holes per UV unit"),
                  "outer_radius": (0.35, 0.0, 0.5, "hole cells"),
                  "inner_radius": (0.15, 0.0, 0.5, "hole cells"),
                  "slope": (2.0, 0.0, 100.0, "depth per radius"),
                  "offset": ([0.0, 0.0], -1e3, 1e3, "UV units")},
    "sine_stripe": {"frequency": (2.0, 0.0, 1000.0, "waves per UV unit"),
                    "width": (0.1, 0.0, 1.0, "UV units"),
                    "offset": (0.5, -1e3, 1e3, "UV units"),
                    "amplitude": (0.15, 0.0, 1.0, "UV units"),
                    "height": (0.8, 0.0, 1.0, "sine of the edge tilt"),
                    "speed": (0.0, -1e3, 1e3, "waves per second")},
}
_BODY_SIZES = {
    "sphere": ("radius",),
    "cylinder": ("radius", "height"),
    "cone": ("radius_bottom", "radius_top", "height"),
    "box": ("size",),
    "rounded_box": ("size", "radius"),
    "torus": ("major_radius", "minor_radius"),
}
_VECTOR_SIZES = ("size",)
_MAX_SIZE = 4.0


# --------------------------------------------------------------------------------------------
# validation
def _number(value, where, lo=-math.inf, hi=math.inf, *, open_lo=False, unit=""):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{where}={value!r}: must be a finite number")
    bad = value < lo or value > hi or (open_lo and value <= lo)
    if bad:
        low = f"> {lo:g}" if open_lo else f"≥ {lo:g}"
        unit = f" {unit}" if unit else ""
        raise ValueError(f"{where}={value!r}: allowed is {low} and ≤ {hi:g}{unit}")
    return float(value)


def _vector(value, where, length=3, lo=-math.inf, hi=math.inf, *, open_lo=False, unit=""):
    if isinstance(value, (int, float)) and not isinstance(value, bool) and length == 2:
        value = [value, value]
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ValueError(f"{where}={value!r}: must be a list of {length} numbers")
    return [_number(v, f"{where}[{i}]", lo, hi, open_lo=open_lo, unit=unit) for i, v in enumerate(value)]


def _material(spec, where, default=DEFAULT_MATERIAL):
    return {"color": _vector(spec.get("color", default["color"]), f"{where}.color", 3, 0.0, 1.0),
            "roughness": _number(spec.get("roughness", default["roughness"]), f"{where}.roughness", 0.0, 1.0),
            "metallic": _number(spec.get("metallic", default["metallic"]), f"{where}.metallic", 0.0, 1.0)}


def _check_keys(spec, allowed, where):
    if not isinstance(spec, dict):
        raise ValueError(f"{where}={spec!r}: must be a table/dict")
    unknown = sorted(set(spec) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r}; allowed are {', '.join(sorted(allowed))}")


def euler_matrix(rotation_deg):
    """Rotation matrix (3, 3) of Euler XYZ angles in degrees (Blender's order: R = Rz·Ry·Rx)."""
    x, y, z = (math.radians(a) for a in rotation_deg)
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def body_extent(body):
    """Half extents (3,) of the axis-aligned box around a validated body, about its position."""
    matrix = euler_matrix(body["rotation"])
    axis = matrix[:, 2]
    perp = np.sqrt(np.maximum(1.0 - axis**2, 0.0))  # extent of a unit disc normal to the axis
    kind = body["type"]
    if kind == "sphere":
        return np.full(3, body["radius"])
    if kind == "cylinder":
        return np.abs(axis) * body["height"] / 2 + perp * body["radius"]
    if kind == "cone":
        h = body["height"] / 2
        return np.maximum(np.abs(axis) * h + perp * body["radius_top"], np.abs(axis) * h + perp * body["radius_bottom"])
    if kind in ("box", "rounded_box"):
        return np.abs(matrix) @ (np.asarray(body["size"]) / 2)
    if kind == "torus":
        return perp * body["major_radius"] + body["minor_radius"]
    raise AssertionError(kind)


def _validate_body(spec, where, depth):
    kind = spec.get("type") if isinstance(spec, dict) else None
    if kind not in BODIES:
        raise ValueError(f"{where}.type={kind!r}: allowed are {', '.join(BODIES)}")
    sizes = _BODY_SIZES[kind]
    _check_keys(spec, ("type", "position", "rotation", "color", "roughness", "metallic", *sizes), where)
    body = {"type": kind,
            "position": _vector(spec.get("position", [0.5, 0.5, -depth]), f"{where}.position", 3, -8.0, 8.0, unit="cell units"),
            "rotation": _vector(spec.get("rotation", [0.0, 0.0, 0.0]), f"{where}.rotation", 3, -360.0, 360.0, unit="degrees"),
            **_material(spec, where)}
    for size in sizes:
        if size not in spec:
            raise ValueError(f"{where}: a {kind} needs {', '.join(sizes)}; {size!r} is missing")
        if size in _VECTOR_SIZES:
            body[size] = _vector(spec[size], f"{where}.{size}", 3, 0.0, _MAX_SIZE, open_lo=True, unit="cell units")
        elif kind == "cone" and size.startswith("radius_"):
            body[size] = _number(spec[size], f"{where}.{size}", 0.0, _MAX_SIZE, unit="cell units")
        else:
            body[size] = _number(spec[size], f"{where}.{size}", 0.0, _MAX_SIZE, open_lo=True, unit="cell units")
    if kind == "cone" and body["radius_bottom"] == 0.0 and body["radius_top"] == 0.0:
        raise ValueError(f"{where}: radius_bottom and radius_top are both 0; one must be > 0")
    if kind == "rounded_box" and body["radius"] > min(body["size"]) / 2:
        raise ValueError(f"{where}.radius={body['radius']!r}: allowed is ≤ half the smallest edge ({min(body['size']) / 2:g})")
    if kind == "torus" and body["minor_radius"] > body["major_radius"]:
        raise ValueError(f"{where}.minor_radius={body['minor_radius']!r}: allowed is ≤ major_radius ({body['major_radius']:g})")
    top = body["position"][2] + body_extent(body)[2]
    if top > 1e-6:
        raise ValueError(f"{where}: the body rises to z={top:.4g} above the surface; allowed is z ≤ 0 "
                         "(lower its position or shrink it)")
    return body


def _validate_ornament(spec, where, index):
    kind = spec.get("type") if isinstance(spec, dict) else None
    if kind not in ORNAMENTS:
        raise ValueError(f"{where}.type={kind!r}: allowed are {', '.join(ORNAMENTS)}")
    params = _ORNAMENT_PARAMS[kind]
    extra = ("inner_color",) if kind == "hole_grid" else ()
    _check_keys(spec, ("type", "z", "color", "roughness", "metallic", *extra, *params), where)
    ornament = {"type": kind, "z": _number(spec.get("z", index), f"{where}.z"), **_material(spec, where)}
    for name, (default, lo, hi, unit) in params.items():
        value = spec.get(name, default)
        if name in ("count", "offset") and kind == "hole_grid":
            ornament[name] = _vector(value, f"{where}.{name}", 2, lo, hi, unit=unit)
        else:
            open_lo = name in ("outer_radius", "width", "slope")
            ornament[name] = _number(value, f"{where}.{name}", lo, hi, open_lo=open_lo, unit=unit)
    if kind == "hole_grid":
        ornament["inner_color"] = _vector(spec.get("inner_color", [0.05, 0.05, 0.05]), f"{where}.inner_color", 3, 0.0, 1.0)
        if ornament["inner_radius"] > ornament["outer_radius"]:
            raise ValueError(f"{where}.inner_radius={ornament['inner_radius']!r}: allowed is ≤ outer_radius "
                             f"({ornament['outer_radius']:g})")
    return ornament


def validate(spec):
    """Check a pattern dict and return it normalised (every default filled in, floats).

    Raises ``ValueError`` naming the key path (e.g. ``bodies[1].radius``), the value and what is
    allowed. Idempotent: a validated pattern validates to itself.
    """
    if not isinstance(spec, dict):
        raise ValueError(f"pattern={spec!r}: must be a table/dict")
    kind = spec.get("kind", "raytraced")
    if kind not in KINDS:
        raise ValueError(f"kind={kind!r}: allowed are {', '.join(KINDS)}")
    common = ("name", "kind", "base", "description")
    pattern = {"name": str(spec.get("name", "pattern")), "kind": kind,
               "description": str(spec.get("description", "")),
               "base": _material(spec.get("base", {}), "base", {**DEFAULT_MATERIAL, "color": [0.5, 0.5, 0.5]})}
    if "base" in spec:
        _check_keys(spec["base"], ("color", "roughness", "metallic"), "base")
    if kind == "2d":
        _check_keys(spec, (*common, "ornaments"), "pattern")
        ornaments = spec.get("ornaments")
        if not isinstance(ornaments, list) or not ornaments or len(ornaments) > MAX_BODIES:
            raise ValueError(f"ornaments={ornaments!r}: must be a list of 1 to {MAX_BODIES} ornaments")
        pattern["ornaments"] = [_validate_ornament(o, f"ornaments[{i}]", i) for i, o in enumerate(ornaments)]
        return pattern
    _check_keys(spec, (*common, "tiles", "depth", "silhouette", "reach", "bodies"), "pattern")
    pattern["tiles"] = _vector(spec.get("tiles", [4, 4]), "tiles", 2, 1.0, 1000.0, unit="cells per UV unit")
    pattern["depth"] = _number(spec.get("depth", 0.25), "depth", 0.0, 4.0, open_lo=True, unit="cell units")
    silhouette = spec.get("silhouette", False)
    if not isinstance(silhouette, bool):
        raise ValueError(f"silhouette={silhouette!r}: must be true or false")
    pattern["silhouette"] = silhouette
    reach = spec.get("reach", 1)
    if isinstance(reach, bool) or not isinstance(reach, int) or not 1 <= reach <= 3:
        raise ValueError(f"reach={reach!r}: allowed is a whole number 1 to 3 (neighbour cells on each side)")
    pattern["reach"] = reach
    bodies = spec.get("bodies")
    if not isinstance(bodies, list) or not bodies or len(bodies) > MAX_BODIES:
        raise ValueError(f"bodies={bodies!r}: must be a list of 1 to {MAX_BODIES} bodies")
    pattern["bodies"] = [_validate_body(b, f"bodies[{i}]", pattern["depth"]) for i, b in enumerate(bodies)]
    return pattern


def overhang(pattern):
    """How far (cell units) the bodies of a validated raytraced pattern reach out of their cell."""
    worst = 0.0
    for body in pattern["bodies"]:
        ext = body_extent(body)
        x, y = body["position"][:2]
        worst = max(worst, ext[0] - x, x + ext[0] - 1.0, ext[1] - y, y + ext[1] - 1.0)
    return max(worst, 0.0)


def presets():
    """Names of the shipped presets (files in ``addon/presets/patterns``)."""
    return sorted(p.stem for p in PRESET_DIR.glob("*.toml")) + sorted(p.stem for p in PRESET_DIR.glob("*.json"))


def load(source):
    """A validated pattern from a dict, a ``.json``/``.toml`` path or a preset name."""
    if isinstance(source, dict):
        return validate(source)
    path = Path(source)
    if path.suffix.lower() not in (".json", ".toml"):
        names = presets()
        if str(source) not in names:
            raise ValueError(f"pattern={str(source)!r}: not a .json/.toml file nor a preset; presets are {', '.join(names)}")
        path = next(p for p in (PRESET_DIR / f"{source}.toml", PRESET_DIR / f"{source}.json") if p.is_file())
    if not path.is_file():
        raise ValueError(f"pattern={str(path)!r}: no such file")
    text = path.read_text(encoding="utf-8")
    try:
        if path.suffix.lower() == ".json":
            spec = json.loads(text)
        else:
            import tomllib

            spec = tomllib.loads(text)
    except ValueError as error:  # json.JSONDecodeError and tomllib.TOMLDecodeError
        raise ValueError(f"pattern={str(path)!r}: cannot be parsed: {error}") from None
    return validate(spec)


def blank_outputs(n, base):
    """The outputs (see the package docstring) of ``n`` pixels showing material ``base``, flat."""
    return {"color": np.tile(np.asarray(base["color"], np.float64), (n, 1)),
            "roughness": np.full(n, base["roughness"]), "metallic": np.full(n, base["metallic"]),
            "normal": np.tile([0.0, 0.0, 1.0], (n, 1)), "depth": np.zeros(n), "id": np.zeros(n),
            "alpha": np.ones(n), "shadow": np.ones(n)}
