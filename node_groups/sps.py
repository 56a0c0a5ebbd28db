# SPDX-License-Identifier: GPL-3.0-or-later
"""SubPixelSurface (SPS) node group: brushed metal and micro-particle paint (thesis §4.5).

Per shading point, Listing 8's 3 × 3 height patch is hashed from the UV, its normals come
from Listing 6's 4-neighbour scheme, Formula 4.3 turns them by the brush angle, and the
material combines all N normals:

- ``mode="pbr"`` (default): an energy-bounded mixture, weights 1/N, of one Diffuse and one
  GGX Glossy BSDF per normal (the thesis' "scaled" combination as closures);
- ``mode="classic"``: the thesis' explicit ambient + Lambert + Phong per normal, with a
  light-direction input, combined scaled, saturated or max (§4.5.4), through Emission;
  optionally with SPS environment mapping (Listing 10): one lookup with the averaged
  normal, or one per normal.

The hashed strokes follow the brush direction everywhere (a stream function of the direction
field, see :func:`bumpkit.addon.core.sps.brush_frame`): LINEAR strokes curve as the direction
turns, RADIAL ones are circles at Angle 0, spirals otherwise (with a seam on the ray from the
centre towards −U) and rays at 90°.
The numbers are those of :mod:`bumpkit.addon.core.sps` (same float32 operations, same order).
Only the nodes the options need are built (the hash and the per-sample normal are two small
shared sub-groups, so large N stays quick to build). A mesh without UVs is refused by
:func:`apply_material` with a message naming the object. Used anyway, the group still shades:
the UV is then 0 (one constant patch), and where the Tangent node yields no tangent
(length < 0.5) the anisotropy blend is 0, i.e. the plain shading normal; never black.
The bitangent follows the UV map's tangent sign, so mirrored UV islands keep the brush
direction of their UVs (the OSL script takes the sign as its TangentSign input).
"""

import math

import bpy

from ..addon import compat
from ..addon.core import sps as core
from .graph import Graph, Technique, add_param, add_socket, ensure_group
from .idioms import bitangent_sign, fold, select

GROUP_NAME = "Bumpkit SPS"

PARAMS = core.PARAMS  # every public parameter: unit, default, range
TECHNIQUE = Technique("sps", GROUP_NAME, version=1, parameters=tuple(PARAMS.values()))
DEFAULT_LIGHT = (0.0, 0.0, 1.0)
DEFAULT_DIRECTION = (1.0, 0.0, 0.0)
DEFAULT_CENTRE = (0.5, 0.5, 0.0)

MODES = ("pbr", "classic")
DIFFUSE_PATCHES = ("shared", "separate", "plain")
MASKS = ("none", "sine", "input")
ENVIRONMENTS = ("none", "average", "per_normal")
COMBINES = ("scaled", "saturated", "max")
MAX_NODE_SAMPLES = 24

DEFAULTS = {"samples": 9, "mode": "pbr", "direction": "GLOBAL", "diffuse": "shared", "mask": "none",
            "environment": "none", "combine": "scaled", "sample_outputs": False, "uv_map": "",
            "environment_image": ""}

PRESETS = {
    "brushed": {},
    # micro-particle paint: random directions per cell instead of a brush, short strokes
    "particles": {"direction": "RANDOM"},
}
PRESET_VALUES = {"brushed": {}, "particles": {"Stretch": 1.0, "Repeat": 400.0, "Strength": 2.0,
                                               "Metallic": 0.6, "Roughness": 0.15}}


def _choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name}={value!r}: allowed are {', '.join(map(str, allowed))}")
    return value


def check_options(options=None, **overrides):
    """Complete and check the options; returns a new dict (raises ValueError naming the option)."""
    opts = dict(DEFAULTS)
    opts.update(options or {})
    opts.update(overrides)
    unknown = set(opts) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"option {sorted(unknown)[0]!r}: allowed are {', '.join(sorted(DEFAULTS))}")
    samples = opts["samples"]
    if (not isinstance(samples, int) or isinstance(samples, bool) or samples < 3 or samples % 3
            or samples > MAX_NODE_SAMPLES):
        raise ValueError(f"samples={samples!r}: allowed are 3, 6, … {MAX_NODE_SAMPLES} (multiples of 3)")
    _choice("mode", opts["mode"], MODES)
    _choice("direction", opts["direction"], core.DIRECTION_MODES)
    _choice("diffuse", opts["diffuse"], DIFFUSE_PATCHES)
    _choice("mask", opts["mask"], MASKS)
    _choice("environment", opts["environment"], ENVIRONMENTS)
    _choice("combine", opts["combine"], COMBINES)
    if opts["environment"] != "none":
        if opts["mode"] != "classic":
            raise ValueError(f"environment={opts['environment']!r}: needs mode='classic' "
                             "(in 'pbr' mode the glossy closures already reflect the world)")
        if opts["environment_image"] not in bpy.data.images:
            raise ValueError(f"environment_image={opts['environment_image']!r}: not an image of this file")
    return opts


def used_params(opts):
    """Names of the group inputs the options need, in interface order."""
    names = ["Repeat", "Stretch", "Strength"]
    if opts["diffuse"] != "plain":
        names.append("Diffuse Ratio")
    names.append("Anisotropy")
    direction = opts["direction"]
    if direction in ("GLOBAL", "LINEAR", "RADIAL"):
        names.append("Angle")
    if direction == "LINEAR":
        names.append("Twist")
    if direction in ("LINEAR", "RADIAL"):
        names.append("Centre")
    if direction == "INPUT":
        names.append("Direction")
    if opts["mask"] == "input":
        names.append("Mask")
    if opts["mask"] == "sine":
        names += ["Sine Frequency", "Sine Amplitude", "Sine Width", "Sine Speed", "Time"]
    names.append("Color")
    if opts["mode"] == "pbr":
        names += ["Roughness", "Metallic", "Specular"]
    else:
        names += ["Light Direction", "Ambient", "Phong Intensity", "Shininess"]
        if opts["environment"] != "none":
            names.append("Environment Factor")
    return names


VECTOR_DEFAULTS = {"Color": (0.8, 0.8, 0.8, 1.0), "Light Direction": DEFAULT_LIGHT,
                   "Direction": DEFAULT_DIRECTION, "Centre": DEFAULT_CENTRE}


def _interface(tree, opts):
    for name in used_params(opts):
        param = PARAMS[name]
        if name in VECTOR_DEFAULTS:
            unit = f" ({param.unit})" if param.unit else ""
            add_socket(tree, name, "INPUT", param.socket_type, default=VECTOR_DEFAULTS[name],
                       description=param.description + unit)
        else:
            add_param(tree, param)
    add_socket(tree, "Shader", "OUTPUT", "NodeSocketShader")
    add_socket(tree, "Normal", "OUTPUT", "NodeSocketVector", description="averaged specular normal (world)")
    if opts["sample_outputs"]:
        for k in range(opts["samples"]):
            add_socket(tree, f"Normal {k + 1}", "OUTPUT", "NodeSocketVector")
        if opts["diffuse"] != "plain":
            for k in range(opts["samples"]):
                add_socket(tree, f"Diffuse Normal {k + 1}", "OUTPUT", "NodeSocketVector")
        add_socket(tree, "Anisotropy Mask", "OUTPUT", "NodeSocketFloat")


class _Builder:
    """Builds the group for checked options; one method per idea of the thesis."""

    def __init__(self, tree, opts):
        self.tree, self.opts = tree, opts
        self.g = Graph(tree)

    # inputs -------------------------------------------------------------------------------
    def _uv(self):
        node = self.g.node("ShaderNodeUVMap")
        node.uv_map = self.opts["uv_map"]
        return self.g.out(node, "UV")

    def frame(self):
        """World tangent frame: T (UV-map tangent), B = ±N × T, N; and 'has tangent' (0/1).

        The Tangent node is unsigned; the sign of the UV map (−1 on mirrored islands) is read
        by :func:`.idioms.bitangent_sign`.
        """
        g = self.g
        tangent = g.node("ShaderNodeTangent", direction_type="UV_MAP")
        tangent.uv_map = self.opts["uv_map"]
        t = g.out(tangent, "Tangent")
        n = g.out(g.node("ShaderNodeNewGeometry"), "Normal")
        nxt = g.cross(n, t)
        b = g.scale(nxt, bitangent_sign(g, nxt, self.opts["uv_map"]))
        valid = g.greater(g.length(t), 0.5)
        return t, b, n, valid

    def select(self, ok, value, default):
        """``value`` where ``ok`` is 1, ``default`` where it is 0 (exact, unlike a Mix node)."""
        return select(self.g, ok, value, default)

    # brush frame (core.brush_frame) ------------------------------------------------------------
    def _cos_sin_deg(self, degrees):
        g = self.g
        phi = g.math("FLOORED_MODULO", degrees, 360.0) * float(core.F32(math.pi / 180.0))
        return g.math("COSINE", phi), g.math("SINE", phi)

    def brush_frame(self, uv):
        g, mode = self.g, self.opts["direction"]
        u, v = uv.x, uv.y
        rep = g.input("Repeat")
        if mode == "RADIAL":
            centre = g.input("Centre")
            du, dv = u - centre.x, v - centre.y
            r = g.sqrt(du * du + dv * dv)
            ok = g.greater(r, 1e-12)
            safe = r + (1.0 - ok)  # r where r > 1e-12, else ≈ 1
            tc = self.select(ok, (-dv) / safe, 1.0)
            ts = self.select(ok, du / safe, 0.0)
            ca, sa = self._cos_sin_deg(g.input("Angle"))
            c = tc * ca - ts * sa
            s = ts * ca + tc * sa
            theta = g.math("ARCTAN2", dv, du)
            log_r = g.math("LOGARITHM", g.max(r, core.RADIAL_MIN_RADIUS), math.e)
            spiral = g.math("EXPONENT", log_r * ca + theta * sa)
            return c, s, (theta * r) * rep, spiral * rep
        if mode == "GLOBAL":
            c, s = self._cos_sin_deg(g.input("Angle"))
        elif mode == "LINEAR":
            return self.linear_frame(u, v, rep)
        elif mode == "INPUT":
            d = g.input("Direction")
            dx, dy = d.x, d.y
            length = g.sqrt(dx * dx + dy * dy)
            ok = g.greater(length, 1e-12)
            safe = length + (1.0 - ok)
            c = self.select(ok, dx / safe, 1.0)
            s = self.select(ok, dy / safe, 0.0)
        else:  # RANDOM
            phi = self.hash_node(u * rep, v * rep, 1.0, 288.0)[0] * float(core.F32(2.0 * math.pi))
            c, s = g.math("COSINE", phi), g.math("SINE", phi)
        pu, pv = u * rep, v * rep
        return c, s, pu * c + pv * s, pv * c - pu * s

    def linear_frame(self, u, v, rep):
        """LINEAR: φ(u) = angle + twist·(u − cu); strokes v + ln|cos φ|/k = const (core.brush_frame)."""
        g = self.g
        angle, twist = g.input("Angle"), g.input("Twist")
        c, s = self._cos_sin_deg(angle + twist * (u - g.input("Centre").x))
        c0, s0 = self._cos_sin_deg(angle)
        k = twist * float(core.F32(math.pi / 180.0))
        curved = 1.0 - g.less(g.abs(k), core.LINEAR_MIN_TWIST)
        safe_k = self.select(curved, k, 1.0)
        log_cos = g.math("LOGARITHM", g.max(g.abs(c), core.LINEAR_MIN_COS), math.e)
        across = self.select(curved, (v + log_cos / safe_k) * rep, (v * c0 - u * s0) * rep)
        return c, s, (u * c0 + v * s0) * rep, across

    # hash and patch (core.hash_cell, core.height_patch) --------------------------------------
    def hash_node(self, seed_x, seed_y, multiplier, salt, copy=0, half=0.5):
        """One ``Bumpkit SPS Hash`` group node: (raw hash r, biased height r·half + 0.5)."""
        group = hash_group(bool(copy))
        inputs = {"Seed X": seed_x, "Seed Y": seed_y, "Multiplier": float(multiplier), "Half": half}
        if copy:
            inputs["Key"] = float(core.copy_key(copy, salt))
        else:
            inputs["Salt"] = float(salt)
        node = self.g.node("ShaderNodeGroup", inputs, node_tree=group)
        return self.g.out(node, "Value"), self.g.out(node, "Height")

    def height_patch(self, seed_x, seed_y, salt, copy):
        """Listing 8: h[j][i] = rnd(seed · c_ij)·(±0.5) + 0.5, row 1 negative."""
        h = [[None] * 3 for _ in range(3)]
        for j in range(3):
            for i in range(3):
                salt_ij = (j * 3 + i + salt) % core.HASH_PRIME
                h[j][i] = self.hash_node(seed_x, seed_y, core.multiplier(i, j), salt_ij, copy,
                                         -0.5 if j == 1 else 0.5)[1]
        return h

    # normals (core.four_neighbour_normal, rotate_z, blend_normals, to_world) -----------------
    def sample_normal(self, h, i, j, strength, c, s, blend, frame):
        """One ``Bumpkit SPS Normal`` group node: the world normal of patch point (i, j)."""
        t, b, n, _ = frame
        inputs = {"Height": h[j][i], "Right": h[j][(i + 1) % 3], "Left": h[j][(i - 1) % 3],
                  "Up": h[(j + 1) % 3][i], "Down": h[(j - 1) % 3][i], "Strength": strength,
                  "Cos": c, "Sin": s, "Blend": blend, "Tangent": t, "Bitangent": b, "Normal": n}
        node = self.g.node("ShaderNodeGroup", inputs, node_tree=normal_group())
        return self.g.out(node, "Normal")

    # steering (core.sine_mask) -------------------------------------------------------------
    def blend(self, uv, valid):
        g, opts = self.g, self.opts
        blend = g.input("Anisotropy")
        mask = None
        if opts["mask"] == "input":
            mask = g.input("Mask")
        elif opts["mask"] == "sine":
            u = uv.x + g.input("Time") * g.input("Sine Speed")
            v = (uv.y - 0.5) * 2.0
            base = g.math("SINE", u * g.input("Sine Frequency") * float(core.F32(2.0 * math.pi)))
            base = base * g.input("Sine Amplitude")
            mask = g.less(g.abs(v - base), g.input("Sine Width") / 2.0)
        if mask is not None:
            blend = blend * mask
        return blend * valid, mask

    # combination ----------------------------------------------------------------------------
    def add_all(self, shaders):
        g = self.g
        return fold(shaders, lambda total, shader: g.out(g.node("ShaderNodeAddShader", [total, shader])))

    def pbr(self, spec, diff, frame):
        g, count = self.g, self.opts["samples"]
        colour, metallic, specular = g.input("Color"), g.input("Metallic"), g.input("Specular")
        dielectric = 1.0 - metallic
        white_part = specular * dielectric
        glossy_weight = g.scale(g.scale(colour, metallic) + g.combine(white_part, white_part, white_part),
                                1.0 / count)
        roughness = g.input("Roughness")
        shaders = []
        if diff is None:  # one diffuse lobe on the plain normal
            shaders.append(g.out(g.node("ShaderNodeBsdfDiffuse", {"Color": g.scale(colour, dielectric * (1.0 - specular)),
                                                                    "Normal": frame[2]})))
        else:
            diffuse_weight = g.scale(colour, dielectric * (1.0 - specular) * (1.0 / count))
        for k in range(count):
            if diff is not None:
                shaders.append(g.out(g.node("ShaderNodeBsdfDiffuse", {"Color": diffuse_weight, "Normal": diff[k]})))
            glossy = g.node("ShaderNodeBsdfGlossy", {"Color": glossy_weight, "Roughness": roughness,
                                                     "Normal": spec[k]}, distribution="GGX")
            shaders.append(g.out(glossy))
        return self.add_all(shaders)

    def classic(self, spec, diff, frame, average):
        """ambient + Σ (Lambert + Phong) per normal (core.classic_shading), Listing 10's EM."""
        g, opts, count = self.g, self.opts, self.opts["samples"]
        colour = g.input("Color")
        light = g.normalize(g.input("Light Direction"))
        view = g.out(g.node("ShaderNodeNewGeometry"), "Incoming")
        shininess, phong = g.input("Shininess"), g.input("Phong Intensity")
        highlights = []
        for k in range(count):
            ndl_s = g.dot(spec[k], light)
            reflected = g.scale(spec[k], ndl_s * 2.0) - light
            rdv = g.max(g.dot(reflected, view), 0.0)
            highlights.append(phong * rdv ** shininess)
        if diff is None:  # one Lambert term on the plain normal stands for N equal ones
            lambert = g.max(g.dot(frame[2], light), 0.0)
            diffuse_sum = lambert * float(count) if opts["combine"] == "saturated" else lambert
        else:
            diffuse_sum = self._combine_scalars([g.max(g.dot(n, light), 0.0) for n in diff])
        specular_sum = self._combine_scalars(highlights)
        ambient = g.scale(colour, g.input("Ambient"))
        lit = g.scale(colour, diffuse_sum)
        env = self.environment(spec, average, view) if opts["environment"] != "none" else None
        if env is not None:  # Listing 10: (ambient + diffuse)·lerp(env, 1, f) + specular
            factor = g.clamp(g.input("Environment Factor"))
            env = env + g.scale(g.combine(1.0, 1.0, 1.0) - env, factor)
            base = (ambient + lit) * env
        else:
            base = ambient + lit
        colour_out = base + g.combine(specular_sum, specular_sum, specular_sum)
        if opts["combine"] == "saturated":
            sep = g.separate(colour_out)
            colour_out = g.combine(*(g.min(c, 1.0) for c in sep))
        emission = g.node("ShaderNodeEmission", {"Color": colour_out, "Strength": 1.0})
        return g.out(emission)

    def _combine_scalars(self, values):
        g, combine = self.g, self.opts["combine"]
        if combine == "max":
            return fold(values, g.max)
        total = fold(values)
        return total * (1.0 / len(values)) if combine == "scaled" else total

    def environment(self, spec, average, view):
        g = self.g
        image = bpy.data.images[self.opts["environment_image"]]

        def lookup(normal):
            direction = g.vmath("REFLECT", -view, normal)
            tex = g.node("ShaderNodeTexEnvironment", {"Vector": direction})
            tex.image = image
            return g.out(tex, "Color")

        if self.opts["environment"] == "average":
            return lookup(average)
        return g.scale(fold([lookup(n) for n in spec]), 1.0 / len(spec))

    # the whole group ------------------------------------------------------------------------
    def build(self):
        g, opts = self.g, self.opts
        _interface(self.tree, opts)
        uv = self._uv()
        frame = self.frame()
        c, s, along, across = self.brush_frame(uv)
        seed_x, seed_y = along * g.input("Stretch"), across
        blend, mask = self.blend(uv, frame[3])
        strength = g.clamp(g.input("Strength"), 0.0, PARAMS["Strength"].max)
        diffuse_strength = strength * g.input("Diffuse Ratio") if opts["diffuse"] != "plain" else None
        spec, diff = [], [] if opts["diffuse"] != "plain" else None
        entries = core.sample_entries(opts["samples"])
        for copy in sorted({p for p, _, _ in entries}):
            h = self.height_patch(seed_x, seed_y, 0.0, copy)
            hd = self.height_patch(seed_x, seed_y, core.DIFFUSE_SALT, copy) if opts["diffuse"] == "separate" else h
            for p, i, j in entries:
                if p != copy:
                    continue
                spec.append(self.sample_normal(h, i, j, strength, c, s, blend, frame))
                if diff is not None:
                    diff.append(self.sample_normal(hd, i, j, diffuse_strength, c, s, blend, frame))
        average = g.normalize(fold(spec))
        shader = self.pbr(spec, diff, frame) if opts["mode"] == "pbr" else self.classic(spec, diff, frame, average)
        g.output("Shader", shader)
        g.output("Normal", average)
        if opts["sample_outputs"]:
            for k, n in enumerate(spec):
                g.output(f"Normal {k + 1}", n)
            for k, n in enumerate(diff or []):
                g.output(f"Diffuse Normal {k + 1}", n)
            g.output("Anisotropy Mask", blend)


HASH_GROUP = "Bumpkit SPS Hash"
NORMAL_GROUP = "Bumpkit SPS Normal"
SUBGROUP_VERSION = 2


def _permute(g, x):
    """((34 x + 1) x) mod 289 (core.permute)."""
    return g.math("FLOORED_MODULO", (x * 34.0 + 1.0) * x, core.HASH_PRIME)


def _cube_round(g, x):
    """x³ mod 1019 (core.cube_round)."""
    return g.math("FLOORED_MODULO", g.math("FLOORED_MODULO", x * x, core.COPY_PRIME) * x, core.COPY_PRIME)


def _reduce_copy(g, x):
    """x mod 1019, twice (core.reduce_copy)."""
    return g.math("FLOORED_MODULO", g.math("FLOORED_MODULO", x, core.COPY_PRIME), core.COPY_PRIME)


def _build_hash(tree, copy):
    """core.rnd + Listing 8's bias: cell = floor(seed · c); r = hash(cell, salt) for copy 0,
    else the copies' cube rounds from Key = core.copy_key(copy, salt)."""
    keys = ("Key",) if copy else ("Salt",)
    for name in ("Seed X", "Seed Y", "Multiplier", "Half") + keys:
        add_socket(tree, name, "INPUT", "NodeSocketFloat")
    add_socket(tree, "Value", "OUTPUT", "NodeSocketFloat")
    add_socket(tree, "Height", "OUTPUT", "NodeSocketFloat")
    g = Graph(tree)
    c = g.input("Multiplier")
    ix, iy = g.floor(g.input("Seed X") * c), g.floor(g.input("Seed Y") * c)
    if copy:
        h = _cube_round(g, _cube_round(g, g.input("Key") + _reduce_copy(g, ix)) + _reduce_copy(g, iy))
        r = h * float(core.COPY_SCALE)
    else:
        a = _permute(g, g.math("FLOORED_MODULO", ix, core.HASH_PRIME))
        b = _permute(g, a + g.math("FLOORED_MODULO", iy, core.HASH_PRIME))
        r = _permute(g, b + g.input("Salt")) * float(core.HASH_SCALE)
    g.output("Value", r)
    g.output("Height", r * g.input("Half") + 0.5)


def _build_normal(tree):
    """core.four_neighbour_normal → rotate_z (Formula 4.3) → blend_normals → to_world."""
    for name in ("Height", "Right", "Left", "Up", "Down", "Strength", "Cos", "Sin", "Blend"):
        add_socket(tree, name, "INPUT", "NodeSocketFloat")
    for name in ("Tangent", "Bitangent", "Normal"):
        add_socket(tree, name, "INPUT", "NodeSocketVector")
    add_socket(tree, "Normal", "OUTPUT", "NodeSocketVector")
    g = Graph(tree)
    centre, strength = g.input("Height"), g.input("Strength")
    dr, dl, da, db = ((g.input(k) - centre) * strength for k in ("Right", "Left", "Up", "Down"))
    ir, il, ia, ib = (g.math("INVERSE_SQRT", d * d + 1.0) for d in (dr, dl, da, db))
    sx, sy = ia + ib, ir + il
    unit = g.normalize(g.combine(sx * (dl * il - dr * ir), sy * (db * ib - da * ia), sy * sx))
    x, y, z = unit.x, unit.y, unit.z
    c, s, blend = g.input("Cos"), g.input("Sin"), g.input("Blend")
    rx, ry = x * c - y * s, x * s + y * c
    local = g.normalize(g.combine(rx * blend, ry * blend, (z - 1.0) * blend + 1.0))
    world = (g.scale(g.input("Tangent"), local.x) + g.scale(g.input("Bitangent"), local.y)
             + g.scale(g.input("Normal"), local.z))
    g.output("Normal", g.normalize(world))


def hash_group(copy=False):
    """The shared hash sub-group (for patch copies 1, 2, … when ``copy``)."""
    name = HASH_GROUP + (" Copy" if copy else "")
    return ensure_group(name, {"version": SUBGROUP_VERSION, "copy": bool(copy)},
                        lambda tree: _build_hash(tree, copy))


def normal_group():
    """The shared per-sample normal sub-group."""
    return ensure_group(NORMAL_GROUP, {"version": SUBGROUP_VERSION}, _build_normal)


def build(tree, options):
    """Fill the empty node group ``tree`` for ``options`` (checked by :func:`check_options`)."""
    _Builder(tree, check_options(options)).build()


def ensure(options=None, *, name=None, **overrides):
    """The SPS node group ``name`` (default "Bumpkit SPS") for ``options`` (reused when
    unchanged, rebuilt in place otherwise)."""
    opts = check_options(options, **overrides)
    return TECHNIQUE.ensure(opts, lambda tree: build(tree, opts), name)


def node(tree, group, **inputs):
    """A Group node of SPS ``group`` in material ``tree`` with ``inputs`` (name → value) set."""
    group_node = tree.nodes.new("ShaderNodeGroup")
    group_node.node_tree = group
    for key, value in inputs.items():
        if key not in group_node.inputs:
            raise ValueError(f"value {key!r}: not an input of this group "
                             f"({', '.join(s.name for s in group_node.inputs)})")
        group_node.inputs[key].default_value = value
    return group_node


def check_object(obj, uv_map=""):
    """Refuse an object without the UV map SPS needs (its tangent defines the brush frame)."""
    data = getattr(obj, "data", None)
    layers = getattr(data, "uv_layers", None)
    if layers is None or len(layers) == 0:
        raise ValueError(f"object {obj.name!r}: has no UV map; SPS needs UVs for its brush "
                         "direction (without them the group shades with the plain normal)")
    if uv_map and uv_map not in layers:
        raise ValueError(f"uv_map={uv_map!r}: object {obj.name!r} has only {', '.join(l.name for l in layers)}")


def build_material(material, options=None, *, preset="brushed", values=None, group_name=None, **overrides):
    """Fill ``material``'s node tree with the SPS group as its surface; returns the group node.

    ``preset``: ``brushed`` or ``particles`` (micro-particle paint: random directions per
    cell). ``values`` sets group inputs by name. With ``mask='sine'`` the Time input is driven
    by ``frame / fps``, so the mask moves with the frame (Listing 11).
    """
    _choice("preset", preset, tuple(PRESETS))
    merged = dict(PRESETS[preset])
    merged.update(options or {})
    merged.update(overrides)
    opts = check_options(merged)
    inputs = {**PRESET_VALUES[preset], **(values or {})}
    for key, value in inputs.items():
        if key in PARAMS and not hasattr(value, "__len__"):
            PARAMS[key].check(value)
    group = ensure(opts, name=group_name or f"{GROUP_NAME} {material.name}")
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    sps_node = node(tree, group, **inputs)
    sps_node.location = (-250.0, 0.0)
    tree.links.new(sps_node.outputs["Shader"], output.inputs["Surface"])
    if opts["mask"] == "sine":
        curve = sps_node.inputs["Time"].driver_add("default_value")
        fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base
        curve.driver.expression = f"frame / {fps!r}"
    return sps_node


def apply_material(obj, options=None, *, name="SPS", preset="brushed", values=None, **overrides):
    """A new material ``name`` on ``obj`` whose surface is the SPS group; returns (material, group node).

    See :func:`build_material` for ``preset`` and ``values``; ``obj`` must have the UV map.
    """
    merged = {**(options or {}), **overrides}
    check_object(obj, check_options({**PRESETS.get(preset, {}), **merged})["uv_map"])
    material = compat.new_material(name)
    node = build_material(material, merged, preset=preset, values=values, group_name=f"{GROUP_NAME} {name}")
    obj.data.materials.clear()
    obj.data.materials.append(material)
    return material, node


def drive_light_direction(node, light):
    """Drive the group's Light Direction (classic mode) from a light object: the unit direction
    towards it (see :func:`bumpkit.node_groups.lights.drive_light_direction`)."""
    from .lights import drive_light_direction as drive

    if "Light Direction" not in node.inputs:
        raise ValueError(f"node {node.name!r}: has no Light Direction input (use mode='classic')")
    drive(node.inputs["Light Direction"], light)
