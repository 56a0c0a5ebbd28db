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
shared sub-groups, and the hashes and normals of each patch copy one patch group, so large N
stays quick to build). A mesh without UVs is refused by
:func:`apply_material` with a message naming the object. Used anyway, the group still shades:
the UV is then 0 (one constant patch), and where the Tangent node yields no tangent
(length < 0.5) the anisotropy blend is 0, i.e. the plain shading normal; never black.
The bitangent follows the UV map's tangent sign, so mirrored UV islands keep the brush
direction of their UVs (the OSL script takes the sign as its TangentSign input).
"""

from .builder import GROUP_NAME, TECHNIQUE, build, ensure, node
from .material import apply_material, build_material, check_object, drive_light_direction
from .options import (COMBINES, DEFAULT_CENTRE, DEFAULT_DIRECTION, DEFAULT_LIGHT, DEFAULTS, DIFFUSE_PATCHES,
                      ENVIRONMENTS, MASKS, MAX_NODE_SAMPLES, MODES, PARAMS, PRESET_VALUES, PRESETS, check_options,
                      used_params)
from .subgroups import hash_group, normal_group
