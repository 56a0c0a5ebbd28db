# SPDX-License-Identifier: GPL-3.0-or-later
"""Node groups as assets: the catalog builds, the Add menu adds them, the library file holds them."""

import bpy
import pytest

from bumpkit.addon import assets
from bumpkit.addon.compat import new_material
from bumpkit.addon.ui import add_menu
from bumpkit.node_groups import catalog
from conftest import bumpkit_cli
from uilayout import Layout


def test_every_catalog_asset_builds_and_adds_to_a_material(addon):
    material = new_material("M")
    for asset in catalog.ASSETS:
        node = add_menu.add_group_node(material.node_tree, asset.key)
        assert node.node_tree is not None and len(node.node_tree.nodes) > 3, asset.key
    counts = len(bpy.data.node_groups)
    for asset in catalog.ASSETS:  # building again reuses every group
        add_menu.add_group_node(material.node_tree, asset.key)
    assert len(bpy.data.node_groups) == counts
    with pytest.raises(ValueError, match="asset='nope'"):
        add_menu.add_group_node(material.node_tree, "nope")


def test_add_menu_lists_every_asset_by_catalog(addon):
    layout = Layout()
    add_menu.BUMPKIT_MT_add.draw(type("Menu", (), {"layout": layout})(), bpy.context)
    operators = [entry for entry in layout.log if entry[0] == "operator"]
    assert len(operators) == len(catalog.ASSETS)
    assert all(entry == ("operator", "bumpkit.add_node_group") for entry in operators)
    assert not bpy.ops.bumpkit.add_node_group.poll()  # no Shader Editor headless: greyed out, with a reason


def test_library_file_holds_the_assets_in_their_catalogs(tmp_path):
    run = bumpkit_cli("build-assets", "--out", tmp_path)
    blend = tmp_path / assets.BLEND_NAME
    assert run.returncode == 0 and run.stdout == f"wrote {blend}\n", run.stderr
    catalogs = (tmp_path / "blender_assets.cats.txt").read_text()
    for path, uid in catalog.catalogs().items():
        assert f"{uid}:{path}:" in catalogs
    with bpy.data.libraries.load(str(blend), assets_only=True) as (source, _):
        names = set(source.node_groups)
    built = {asset.build().name for asset in catalog.ASSETS}
    assert built <= names
