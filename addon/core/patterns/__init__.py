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

from .flat import evaluate_2d, hole_grid, sine_stripe
from .raytraced import evaluate_raytraced, intersect_body, shadow
from .scene import ortho_plane_uv, view_vector
from .spec import (BODIES, DEFAULT_MATERIAL, KINDS, MAX_BODIES, MIN_VIEW_Z, NODE_BODIES, ORNAMENTS, PRESET_DIR,
                   SHADOW_BIAS, TIME, blank_outputs, body_extent, euler_matrix, load, overhang, presets, validate)


def evaluate(pattern, uv, view=(0.0, 0.0, 1.0), light=None, time=0.0):
    """Outputs of a (validated or raw) pattern; dispatches on ``kind``."""
    pattern = validate(pattern)
    if pattern["kind"] == "2d":
        return evaluate_2d(pattern, uv, time)
    return evaluate_raytraced(pattern, uv, view, light)
