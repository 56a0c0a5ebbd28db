# SPDX-License-Identifier: GPL-3.0-or-later
"""The SPS group's build options and parameters: checked, and which parameters each option set
uses (``bpy`` only to find an environment image in the open file)."""

from ...addon.core import sps as core

PARAMS = core.PARAMS  # every public parameter: unit, default, range
DEFAULT_LIGHT = PARAMS["Light Direction"].default
DEFAULT_DIRECTION = PARAMS["Direction"].default
DEFAULT_CENTRE = PARAMS["Centre"].default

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
        import bpy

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
