# SPDX-License-Identifier: GPL-3.0-or-later
"""Node groups of a file saved by a newer Blender, made to fit this one on load.

From 5.0 the groups may hold Repeat Zones, which shader trees before 5.0 do not run (4.5 opens
such a file and renders another image, without a word): loading a file there replaces each zone by
the unrolled groups this Blender builds (``graph.unroll_saved_repeat_zones``).

From 5.2 the groups keep their Separate XYZ nodes; Cycles before 5.2 holds a shader-stack slot
for every output of one that nothing reads, so a heavy group saved there can overflow Cycles'
stack here and render black. Loading a file turns those reads into dot products in place
(``graph.read_saved_components_as_dots``), the tree this Blender builds itself.
"""

import bpy

from ..node_groups.graph import read_saved_components_as_dots, unroll_saved_repeat_zones


@bpy.app.handlers.persistent
def _on_load_post(*_args):
    unroll_saved_repeat_zones()  # first: the unrolled groups are this Blender's, dot products and all
    read_saved_components_as_dots()


def register():
    bpy.app.handlers.load_post.append(_on_load_post)


def unregister():
    if _on_load_post in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_on_load_post)
