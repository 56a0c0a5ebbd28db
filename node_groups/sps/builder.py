# SPDX-License-Identifier: GPL-3.0-or-later
"""The SPS node group itself: its interface and :class:`_Builder`, one method per idea of the thesis."""

import math

import bpy

from ...addon.core import sps as core
from ..graph import Graph, Technique, add_param, add_socket, group_node
from ..idioms import bitangent_sign, fold, select
from ..tags import is_tagged
from .options import PARAMS, check_options, used_params
from .subgroups import hash_group, normal_group

GROUP_NAME = "Bumpkit SPS"
PATCH_GROUP = "Bumpkit SPS Patch"  # one per patch shape, from Graph.call (its name ends in a digest)
TECHNIQUE = Technique("sps", GROUP_NAME, version=3, parameters=tuple(PARAMS.values()))


def _interface(tree, opts):
    for name in used_params(opts):
        param = PARAMS[name]
        if param.socket_type in ("NodeSocketVector", "NodeSocketColor"):  # no range on vector sockets
            unit = f" ({param.unit})" if param.unit else ""
            default = (*param.default, 1.0) if param.socket_type == "NodeSocketColor" else param.default
            add_socket(tree, name, "INPUT", param.socket_type, default=default, description=param.description + unit)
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
    def hash_node(self, seed_x, seed_y, multiplier, salt, copy=0, half=0.5, g=None):
        """One ``Bumpkit SPS Hash`` group node in ``g`` (default: the group's graph): (raw hash r,
        biased height r·half + 0.5). ``salt`` is the Salt of copy 0, else the copy's Key
        (core.copy_key): a number or a socket."""
        g = g or self.g
        group = hash_group(bool(copy))
        inputs = {"Seed X": seed_x, "Seed Y": seed_y, "Multiplier": float(multiplier), "Half": half,
                  "Key" if copy else "Salt": salt}
        node = g.node("ShaderNodeGroup", inputs, node_tree=group)
        return g.out(node, "Value"), g.out(node, "Height")

    @staticmethod
    def cell_keys(salt, copy):
        """The hash constant of each patch cell (i, j): its salt for copy 0, else core.copy_key."""
        keys = {}
        for j in range(3):
            for i in range(3):
                salt_ij = (j * 3 + i + salt) % core.HASH_PRIME
                keys[i, j] = float(core.copy_key(copy, salt_ij)) if copy else float(salt_ij)
        return keys

    def height_patch(self, g, seed_x, seed_y, keys, copy):
        """Listing 8: h[j][i] = rnd(seed · c_ij)·(±0.5) + 0.5, row 1 negative."""
        return [[self.hash_node(seed_x, seed_y, core.multiplier(i, j), keys(i, j), copy, -0.5 if j == 1 else 0.5,
                                g=g)[1] for i in range(3)] for j in range(3)]

    # normals (core.four_neighbour_normal, rotate_z, blend_normals, to_world) -----------------
    @staticmethod
    def sample_normal(g, h, i, j, strength, c, s, blend, frame):
        """One ``Bumpkit SPS Normal`` group node: the world normal of patch point (i, j)."""
        t, b, n = frame
        inputs = {"Height": h[j][i], "Right": h[j][(i + 1) % 3], "Left": h[j][(i - 1) % 3],
                  "Up": h[(j + 1) % 3][i], "Down": h[(j - 1) % 3][i], "Strength": strength,
                  "Cos": c, "Sin": s, "Blend": blend, "Tangent": t, "Bitangent": b, "Normal": n}
        node = g.node("ShaderNodeGroup", inputs, node_tree=normal_group())
        return g.out(node, "Normal")

    def patch_normals(self, copy, cells, inputs):
        """The specular (and diffuse) normals of the ``cells`` (i, j) of patch copy ``copy``, in
        that order: one ``Bumpkit SPS Patch`` group per patch shape, called once per copy with
        the copy's hash keys, because every edit of a node tree costs in proportion to its size
        and one flat tree of N = 24 samples builds slowly."""
        separate = self.opts["diffuse"] == "separate"
        keys = {f"Key {i}{j}": key for (i, j), key in self.cell_keys(0.0, copy).items()}
        if separate:
            keys.update({f"Diffuse Key {i}{j}": key for (i, j), key in self.cell_keys(core.DIFFUSE_SALT, copy).items()})

        def body(g, values):
            frame = (values["Tangent"], values["Bitangent"], values["Normal"])
            shading = values["Cos"], values["Sin"], values["Blend"], frame
            h = self.height_patch(g, values["Seed X"], values["Seed Y"], lambda i, j: values[f"Key {i}{j}"], copy)
            hd = self.height_patch(g, values["Seed X"], values["Seed Y"],
                                   lambda i, j: values[f"Diffuse Key {i}{j}"], copy) if separate else h
            normals = {}
            for k, (i, j) in enumerate(cells):
                normals[f"Normal {k}"] = self.sample_normal(g, h, i, j, values["Strength"], *shading)
                if "Diffuse Strength" in values:
                    normals[f"Diffuse Normal {k}"] = self.sample_normal(g, hd, i, j, values["Diffuse Strength"],
                                                                        *shading)
            return normals

        options = {"copy": bool(copy), "cells": [list(cell) for cell in cells], "diffuse": self.opts["diffuse"]}
        out = self.g.call(PATCH_GROUP, options, body, {**inputs, **keys})
        spec = [out[f"Normal {k}"] for k in range(len(cells))]
        diff = [out[f"Diffuse Normal {k}"] for k in range(len(cells))] if "Diffuse Strength" in inputs else None
        return spec, diff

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
        diffuse = []
        for k in range(count):
            if diff is not None:
                diffuse.append(g.out(g.node("ShaderNodeBsdfDiffuse", {"Color": diffuse_weight, "Normal": diff[k]})))
            glossy = g.node("ShaderNodeBsdfGlossy", {"Color": glossy_weight, "Roughness": roughness,
                                                     "Normal": spec[k]}, distribution="GGX")
            shaders.append(g.out(glossy))
        if not diffuse:
            return self.add_all(shaders)
        # the diffuse lobes behind a Mix Shader whose factor is 0 for a metal: Cycles then skips
        # the nodes only they need (their normals), as their weight would be 0 anyway
        has_diffuse = g.greater(dielectric * (1.0 - specular), 0.0)
        diffuse_part = g.out(g.node("ShaderNodeMixShader", {0: has_diffuse, 2: self.add_all(diffuse)}))
        return self.add_all([*shaders, diffuse_part])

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
        inputs = {"Seed X": seed_x, "Seed Y": seed_y, "Strength": strength, "Cos": c, "Sin": s, "Blend": blend,
                  "Tangent": frame[0], "Bitangent": frame[1], "Normal": frame[2]}
        if diff is not None:
            inputs["Diffuse Strength"] = diffuse_strength
        entries = core.sample_entries(opts["samples"])
        for copy in sorted({p for p, _, _ in entries}):
            copy_spec, copy_diff = self.patch_normals(copy, [(i, j) for p, i, j in entries if p == copy], inputs)
            spec += copy_spec
            if diff is not None:
                diff += copy_diff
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


def build(tree, options):
    """Fill the empty node group ``tree`` for ``options`` (checked by :func:`check_options`)."""
    _Builder(tree, check_options(options)).build()


def ensure(options=None, *, name=None, **overrides):
    """The SPS node group ``name`` (default "Bumpkit SPS") for ``options`` (reused when
    unchanged, rebuilt in place otherwise)."""
    opts = check_options(options, **overrides)
    group = TECHNIQUE.ensure(opts, lambda tree: build(tree, opts), name)
    _remove_unused_patches()
    return group


def _remove_unused_patches():
    """Drop the patch groups no SPS group uses any more, so changing N leaves no copies behind
    (only Bumpkit's own: a group of the user's with a like name stays)."""
    for group in [g for g in bpy.data.node_groups if g.name.startswith(PATCH_GROUP + " ") and g.users == 0
                  and g.library is None and is_tagged(g)]:
        bpy.data.node_groups.remove(group)


node = group_node  # a Group node of an SPS group with its inputs (name → value) set
