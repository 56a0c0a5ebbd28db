# SPDX-License-Identifier: GPL-3.0-or-later
"""BumpPatterns (thesis §4.6): surface detail from implicit functions and 3D bodies, no textures.

numpy reference, no ``bpy``. Two kinds of pattern:

``kind = "2d"`` (§4.6.2-4.6.3, Listing 12)
    Ornaments evaluated at the UV coordinate, drawn in ascending ``z`` order (a later ornament
    covers an earlier one), each with a material and an analytic normal. No parallax.
``kind = "raytraced"`` (§4.6.4-4.6.5)
    Per tile cell a set of bodies. The ray starts at (u, v, 0) in cell coordinates and runs
    along the tangent-space view vector into the material; the nearest hit over the cell and
    its neighbours counts, so bodies may cross cell borders. A miss hits the base plane at
    ``z = -depth`` (or is transparent with ``silhouette = true``). A shadow ray from the hit
    towards the light direction tests the same bodies analytically.

Coordinates
-----------
Tangent space: +X along U, +Y along V, +Z out of the surface. Raytraced patterns work in cell
units: a cell is the unit square [0, 1]² in x, y, and z uses the same unit (the surface is
z = 0, bodies lie below it). ``tiles = [nx, ny]`` cells per UV unit; cells are square on the
object when the UV map is ``nx : ny`` proportional to the surface. View and light vectors point
away from the surface (towards the eye, towards the light), in tangent space.

Pattern format (a dict, or the same as JSON or TOML; :func:`load` reads all three)
----------------------------------------------------------------------------------
Common keys: ``name`` (text), ``kind`` ("2d" or "raytraced", default "raytraced"), ``base``
(the material of the surface between ornaments / of the base plane: ``color`` [r, g, b]
linear 0..1, ``roughness`` 0..1, ``metallic`` 0..1), ``description`` (text).

Materials: every ornament and body may set ``color``, ``roughness``, ``metallic`` (defaults
0.8 grey, 0.4, 0).

2D ornaments (``ornaments = [...]``, at least one):

``hole_grid``: ``count`` holes per UV unit ([nx, ny] or one number, 1..1000, default 8); a cone
into the material of ``outer_radius`` (hole-cell units, 0 < r ≤ 0.5, default 0.35) with the
``slope`` of its wall (depth per radius, > 0 up to 100, default 2: the thesis' normal
normalize(−d, 0.5)), bounded inside by a disc of ``inner_radius`` (0 ≤ r ≤ outer_radius,
default 0.15) of constant ``inner_color`` (default 0.05 grey) with the flat normal. ``offset``
[du, dv] (UV units, −1000..1000, default [0, 0]) moves the grid: hole centres sit at
``offset + (k + ½) / count``.

``sine_stripe``: the centre line ``v = offset + amplitude·sin(2π(frequency·u + speed·time))``
(``offset`` UV units, default 0.5; ``amplitude`` UV units 0..1, default 0.15; ``frequency``
waves per UV unit 0..1000, default 2; ``speed`` waves per second, default 0, with the ``time``
input in seconds), ``width`` in UV units (0 < w ≤ 1, default 0.1), ``height`` the sine of the
normal's tilt at the stripe's edges (0..1, default 0.8). The thesis' listing tilts the normal
along V only; here it tilts across the curve (the same where the curve is flat).

Both take ``z`` (a number, the z-order; default the list index).

Raytraced keys: ``tiles`` ([nx, ny] or one number, 1..1000, default 4), ``depth`` (base plane
below the surface, cell units, 0 < depth ≤ 4, default 0.25), ``silhouette`` (bool, default
false), ``reach`` (neighbour cells tested on each side, 1..3, default 1), ``bodies = [...]``
(1..64). A body has ``type``, ``position`` [x, y, z] (cell units, default [0.5, 0.5, -depth]),
``rotation`` [rx, ry, rz] (degrees, Euler XYZ as in Blender, default 0), a material, and:

- ``sphere``: ``radius``;
- ``cylinder``: ``radius``, ``height`` (along its local Z axis, centred on the position);
- ``cone``: ``radius_bottom`` (at local z = −height/2), ``radius_top``, ``height`` (a capped cone);
- ``box``: ``size`` [sx, sy, sz] (edge lengths);
- ``rounded_box``: ``size``, ``radius`` (of the rounded edges, ≤ half the smallest edge);
- ``torus``: ``major_radius`` (ring, around local Z), ``minor_radius`` (tube).

Sizes are in cell units, > 0 and ≤ 4. No part of a body may rise above the surface (z ≤ 0).
Body IDs are the list index + 1; the base plane is 0.

Outputs (:func:`evaluate`): ``color`` (N, 3), ``roughness``, ``metallic``, ``normal`` (N, 3,
tangent space, unit), ``depth`` (N, cell units below the surface of the hit; 0 for 2D),
``id`` (N, float), ``alpha`` (N), ``shadow`` (N: 1 lit, 0 in shadow or facing away).

Exactness of the neighbour search: a ray is followed through the (2·reach + 1)² cells around
its start, so it is exact while ``depth·tan(view angle) + overhang ≤ reach`` cells, where the
overhang is how far bodies reach out of their own cell; a shadow ray likewise while
``hit depth·tan(light angle) + overhang ≤ reach``. The node group unrolls ``reach = 1`` only.
"""

import json
import math
from pathlib import Path

import numpy as np

from . import intersect
from .params import Param

# the pattern groups' and scripts' one input besides UV and tangent (moving sine stripes)
TIME = Param("Time", 0.0, -1e6, 1e6, unit="s", description="Animation time of moving sine stripes")

PRESET_DIR = Path(__file__).resolve().parent.parent / "presets" / "patterns"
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


# --------------------------------------------------------------------------------------------
# 2D BumpPatterns
def _outputs(n, base):
    return {"color": np.tile(np.asarray(base["color"], np.float64), (n, 1)),
            "roughness": np.full(n, base["roughness"]), "metallic": np.full(n, base["metallic"]),
            "normal": np.tile([0.0, 0.0, 1.0], (n, 1)), "depth": np.zeros(n), "id": np.zeros(n),
            "alpha": np.ones(n), "shadow": np.ones(n)}


def _assign(out, mask, ornament_id, material, normal):
    out["color"][mask] = material["color"]
    out["roughness"][mask] = material["roughness"]
    out["metallic"][mask] = material["metallic"]
    out["normal"][mask] = normal[mask]
    out["id"][mask] = ornament_id


def hole_grid(uv, ornament):
    """(hit, inner, normal) of a hole grid at ``uv`` (N, 2): a cone into the material.

    In hole-cell units q = fract((uv − offset)·count) − ½, r = |q|: inside ``outer_radius``
    the wall's normal is normalize(−slope·q/r, 1); inside ``inner_radius`` a flat disc.
    """
    q = (uv - np.asarray(ornament["offset"])) * np.asarray(ornament["count"])
    q = q - np.floor(q) - 0.5
    r = np.hypot(q[:, 0], q[:, 1])
    hit = r < ornament["outer_radius"]
    inner = r < ornament["inner_radius"]
    direction = q / np.where(r > 0.0, r, 1.0)[:, None]
    normal = np.concatenate([-ornament["slope"] * direction, np.ones((len(uv), 1))], 1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal[inner] = (0.0, 0.0, 1.0)
    return hit, inner, normal


def sine_stripe(uv, ornament, time=0.0):
    """(hit, normal) of a sine stripe at ``uv`` (N, 2), ``time`` in seconds.

    dst = v − centre(u); inside |dst| < width/2 the normal tilts across the curve by
    asin(height · dst / (width/2)).
    """
    phase = 2.0 * np.pi * (ornament["frequency"] * uv[:, 0] + ornament["speed"] * time)
    centre = ornament["offset"] + ornament["amplitude"] * np.sin(phase)
    slope = ornament["amplitude"] * 2.0 * np.pi * ornament["frequency"] * np.cos(phase)
    dst = uv[:, 1] - centre
    half = ornament["width"] / 2.0
    hit = np.abs(dst) < half
    tilt = ornament["height"] * np.clip(dst / half, -1.0, 1.0)
    grad = np.stack([-slope, np.ones_like(slope)], 1)
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    normal = np.concatenate([tilt[:, None] * grad, np.sqrt(np.maximum(1.0 - tilt * tilt, 0.0))[:, None]], 1)
    return hit, normal


def evaluate_2d(pattern, uv, time=0.0):
    """Outputs of a validated 2D pattern at ``uv`` (N, 2); see the module docstring."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    out = _outputs(len(uv), pattern["base"])
    order = sorted(range(len(pattern["ornaments"])), key=lambda i: pattern["ornaments"][i]["z"])
    for index in order:
        ornament = pattern["ornaments"][index]
        if ornament["type"] == "hole_grid":
            hit, inner, normal = hole_grid(uv, ornament)
            _assign(out, hit, index + 1, ornament, normal)
            out["color"][inner] = ornament["inner_color"]
        else:
            hit, normal = sine_stripe(uv, ornament, time)
            _assign(out, hit, index + 1, ornament, normal)
    return out


# --------------------------------------------------------------------------------------------
# Raytraced BumpPatterns
def intersect_body(body, origin, direction, t_min=0.0):
    """First hit (t, normal) of a validated body; ``origin`` in cell coordinates (N, 3).

    The ray is moved into the body's frame (position, then the inverse rotation); the normal
    is rotated back. A ray starting inside a convex body hits at ``t_min`` with the surface's
    normal +Z (the body is cut by the surface plane).
    """
    matrix = euler_matrix(body["rotation"])
    o = (origin - np.asarray(body["position"])) @ matrix  # row vectors: o · R = Rᵀ o
    d = direction @ matrix
    kind = body["type"]
    if kind == "rounded_box":
        t, n = intersect.rounded_box(o, d, np.asarray(body["size"]) / 2, body["radius"], t_min)
        return t, n @ matrix.T
    if kind == "torus":
        t, n = intersect.torus(o, d, body["major_radius"], body["minor_radius"], t_min)
        return t, n @ matrix.T
    if kind == "sphere":
        t_in, t_out, n = intersect.sphere(o, d, body["radius"])
    elif kind == "cylinder":
        t_in, t_out, n = intersect.cylinder(o, d, body["radius"], body["height"] / 2)
    elif kind == "cone":
        t_in, t_out, n = intersect.capped_cone(o, d, body["radius_bottom"], body["radius_top"], body["height"] / 2)
    else:
        t_in, t_out, n = intersect.box(o, d, np.asarray(body["size"]) / 2)
    return intersect.first_hit(t_in, t_out, n @ matrix.T, t_min)


def _nearest(pattern, origin, direction, t_min=0.0):
    """Nearest body hit over the (2·reach+1)² cells around each ray: (t, normal, index+1)."""
    n = len(origin)
    cell = np.floor(origin[:, :2])
    local = origin - np.concatenate([cell, np.zeros((n, 1))], 1)
    best_t = np.full(n, np.inf)
    best_n = np.tile([0.0, 0.0, 1.0], (n, 1))
    best_id = np.zeros(n)
    reach = pattern["reach"]
    for dj in range(-reach, reach + 1):
        for di in range(-reach, reach + 1):
            shifted = local - np.array([di, dj, 0.0])
            for index, body in enumerate(pattern["bodies"]):
                t, normal = intersect_body(body, shifted, direction, t_min)
                closer = t < best_t
                best_t = np.where(closer, t, best_t)
                best_n = np.where(closer[:, None], normal, best_n)
                best_id = np.where(closer, index + 1, best_id)
    return best_t, best_n, best_id


def _unit(v, n):
    v = np.broadcast_to(np.asarray(v, np.float64), (n, 3))
    length = np.linalg.norm(v, axis=1, keepdims=True)
    if (length == 0.0).any():
        raise ValueError("view/light vector of length 0: must be non-zero")
    return v / length


def evaluate_raytraced(pattern, uv, view, light=None):
    """Outputs of a validated raytraced pattern at ``uv`` (N, 2) seen along ``view``.

    ``view`` (3,) or (N, 3): tangent-space vector towards the eye; its z is clamped to
    ≥ ``MIN_VIEW_Z``. ``light`` (3,) or (N, 3): towards the light; ``None`` = no shadow test
    (shadow = 1 everywhere). See the module docstring for the outputs.
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    n = len(uv)
    view = _unit(view, n).copy()
    view[:, 2] = np.maximum(view[:, 2], MIN_VIEW_Z)
    direction = -view
    origin = np.concatenate([uv * np.asarray(pattern["tiles"]), np.zeros((n, 1))], 1)
    t, normal, ids = _nearest(pattern, origin, direction)
    base_t = pattern["depth"] / view[:, 2]
    miss = ~(t < base_t)
    out = _outputs(n, pattern["base"])
    t = np.where(miss, base_t, t)
    normal[miss] = (0.0, 0.0, 1.0)
    ids[miss] = 0.0
    point = origin + t[:, None] * direction
    out["normal"], out["id"], out["depth"] = normal, ids, -point[:, 2]
    for index, body in enumerate(pattern["bodies"]):
        mask = ids == index + 1
        out["color"][mask] = body["color"]
        out["roughness"][mask] = body["roughness"]
        out["metallic"][mask] = body["metallic"]
    if light is not None:
        out["shadow"] = shadow(pattern, point, normal, _unit(light, n))
    if pattern["silhouette"]:
        for key in ("color", "roughness", "metallic", "depth", "shadow"):
            out[key][miss] = 0.0
        out["alpha"][miss] = 0.0
        out["normal"][miss] = (0.0, 0.0, 1.0)
    return out


def shadow(pattern, point, normal, light):
    """1 where the point (N, 3, cell coordinates) sees the light (N, 3), else 0.

    0 where the light is below the surface's horizon or behind the hit's own normal; else a
    shadow ray from ``point + SHADOW_BIAS·normal`` towards the light against all bodies.
    """
    facing = (np.einsum("ij,ij->i", normal, light) > 0.0) & (light[:, 2] > 0.0)
    start = point + SHADOW_BIAS * normal
    t, _, _ = _nearest(pattern, start, light, t_min=0.0)
    return (facing & ~np.isfinite(t)).astype(np.float64)


def evaluate(pattern, uv, view=(0.0, 0.0, 1.0), light=None, time=0.0):
    """Outputs of a (validated or raw) pattern; dispatches on ``kind``."""
    pattern = validate(pattern)
    if pattern["kind"] == "2d":
        return evaluate_2d(pattern, uv, time)
    return evaluate_raytraced(pattern, uv, view, light)


# --------------------------------------------------------------------------------------------
# camera rays of the test scenes (the render driver's conventions, without bpy)
def view_vector(view_deg, azimuth_deg=0.0):
    """Unit vector (3,) from the surface towards the camera (view angle from +Z, azimuth from +X)."""
    theta, phi = math.radians(view_deg), math.radians(azimuth_deg)
    return np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])


def ortho_plane_uv(width, height, *, scale, plane_size, view_deg=0.0, azimuth_deg=0.0):
    """UV (H, W, 2) where the pixel-centre rays of an orthographic camera meet a plane.

    The plane of ``plane_size`` scene units lies at z = 0 centred on the origin, UV 0..1 over
    it; the camera (``render.camera_ortho``) looks at the origin, its wider image side spanning
    ``scale`` units. Row 0 is the top of the image.
    """
    back = view_vector(view_deg, azimuth_deg)
    if math.sin(math.radians(view_deg)) < 1e-12:
        right, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    else:
        right = np.cross([0.0, 0.0, 1.0], back)
        right /= np.linalg.norm(right)
        up = np.cross(back, right)
    pixel = scale / max(width, height)
    x = (np.arange(width) + 0.5 - width / 2) * pixel
    y = (height / 2 - np.arange(height) - 0.5) * pixel
    start = x[None, :, None] * right + y[:, None, None] * up  # points on the image plane through 0
    t = -start[..., 2] / (-back[2])
    hit = start - t[..., None] * back
    return hit[..., :2] / plane_size + 0.5
