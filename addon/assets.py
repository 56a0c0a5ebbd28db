# SPDX-License-Identifier: GPL-3.0-or-later
"""The Bumpkit node-group asset library: built from the builders, registered while enabled.

``build_library(folder)`` writes ``bumpkit_node_groups.blend`` and ``blender_assets.cats.txt``
into ``folder`` (``make assets`` does this into ``node_groups/assets``, which the extension zip
ships). While the add-on is enabled, that folder is an asset library named "Bumpkit".
"""

from pathlib import Path

import bpy

from ..node_groups import catalog
from .files import atomic_output

LIBRARY_NAME = "Bumpkit"
LIBRARY_DIR = Path(__file__).resolve().parent.parent / "node_groups" / "assets"
BLEND_NAME = "bumpkit_node_groups.blend"


def build_library(folder=LIBRARY_DIR):
    """Build every catalog asset, mark it, and write the library; returns the .blend path."""
    if not catalog.ASSETS:
        raise ValueError("node_groups.catalog.ASSETS is empty: there is no node group to put in the library")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    groups = set()
    for asset in catalog.ASSETS:
        group = asset.build()
        group.asset_mark()
        group.asset_data.catalog_id = asset.catalog_id
        group.asset_data.description = asset.description
        groups.add(group)
    lines = ["# Bumpkit node-group catalogs (written by make assets)", "VERSION 1", ""]
    lines += [f"{uid}:{path}:{path.replace('/', '-')}" for path, uid in catalog.catalogs().items()]
    with atomic_output(folder / "blender_assets.cats.txt") as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    blend = folder / BLEND_NAME
    with atomic_output(blend) as tmp:
        bpy.data.libraries.write(str(tmp), groups, fake_user=True)
    return blend


def _library():
    for library in bpy.context.preferences.filepaths.asset_libraries:
        if Path(bpy.path.abspath(library.path)) == LIBRARY_DIR:
            return library
    return None


def register():
    """Add the asset library if its folder was built and no library points there yet."""
    if (LIBRARY_DIR / BLEND_NAME).is_file() and _library() is None:
        bpy.context.preferences.filepaths.asset_libraries.new(name=LIBRARY_NAME, directory=str(LIBRARY_DIR))


def unregister():
    """Remove the library that points into this extension, also one added in an earlier session
    and read back from the saved preferences (its folder goes with the extension)."""
    library = _library()
    if library is not None:
        bpy.context.preferences.filepaths.asset_libraries.remove(library)
