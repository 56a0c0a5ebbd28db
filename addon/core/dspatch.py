# SPDX-License-Identifier: GPL-3.0-or-later
"""The parameters of the DSPatch variation (thesis §4.4.3), no ``bpy``.

The numpy references are :func:`bumpkit.addon.core.brick.vary_bricks` (patches vary a height
per id) and :func:`bumpkit.addon.core.brick.patch_heightmap` (a heightmap made of patches);
the node groups of ``node_groups/dspatch_variation.py`` take these as inputs.
"""

from .params import Param

INTENSITY = Param("Intensity", 0.05, -10.0, 10.0, unit="height units per patch unit",
                  description="patch scale where the mask is 1 (bricks)")
MORTAR_INTENSITY = Param("Mortar Intensity", 0.0, -10.0, 10.0, unit="height units per patch unit",
                         description="patch scale where the mask is 0 (mortar)")
PATCH_SEED = Param("Patch Seed", 0.0, -1e6, 1e6, description="seed of the patch choice per id")
CELLS_X = Param("Cells X", 4.0, 1.0, 1e4, unit="cells per tile", description="patch cells along U")
CELLS_Y = Param("Cells Y", 4.0, 1.0, 1e4, unit="cells per tile", description="patch cells along V")
AMPLITUDE = Param("Amplitude", 0.25, -10.0, 10.0, unit="height units per patch unit", description="patch scale")
OFFSET = Param("Offset", 0.5, -10.0, 10.0, unit="height units", description="height where the patches are 0")
PARAMS = (INTENSITY, MORTAR_INTENSITY, PATCH_SEED, CELLS_X, CELLS_Y, AMPLITUDE, OFFSET)
