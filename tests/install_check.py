# SPDX-License-Identifier: GPL-3.0-or-later
"""Install the extension zip headless into BLENDER_USER_RESOURCES and report what it did.

Run in a fresh process (``python install_check.py ZIP``) with BLENDER_USER_RESOURCES set to a
temporary folder; prints one JSON object. OpenEXR may only come from the bundled wheel: an
import hook hides every other copy, such as the one in the test environment.
"""

import importlib
import importlib.machinery
import json
import os
import sys

ZIP = sys.argv[1]
USER = os.path.realpath(os.environ["BLENDER_USER_RESOURCES"])
MODULE = "bl_ext.user_default.bumpkit"
BUNDLED = ("OpenEXR", "Imath")


class BundledOnly:
    """Find OpenEXR and Imath only on sys.path entries inside the user resources."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] not in BUNDLED:
            return None
        paths = [p for p in sys.path if os.path.realpath(p).startswith(USER)]
        spec = importlib.machinery.PathFinder.find_spec(name, paths)
        if spec is None:
            raise ImportError(f"{name} is not importable from the installed extension")
        return spec


sys.meta_path.insert(0, BundledOnly())

import bpy  # noqa: E402

WATCHED_TYPES = ("Scene", "Material", "Object", "WindowManager", "NodeTree", "ShaderNodeTree",
                 "Image", "World", "Light", "Text", "ViewLayer")


def snapshot():
    handlers = bpy.app.handlers
    return {
        "classes": sorted(dir(bpy.types)),
        "handlers": {n: len(getattr(handlers, n)) for n in dir(handlers) if isinstance(getattr(handlers, n), list)},
        "properties": {t: sorted(getattr(bpy.types, t).bl_rna.properties.keys()) for t in WATCHED_TYPES},
        "asset_libraries": sorted(lib.name for lib in bpy.context.preferences.filepaths.asset_libraries),
    }


def diff(a, b):
    return sorted(key for key in a if a[key] != b[key])


before = snapshot()
bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
report = {"enabled_after_install": MODULE in bpy.context.preferences.addons}
import OpenEXR  # noqa: E402

report["openexr_file"] = os.path.realpath(OpenEXR.__file__)
report["openexr_bundled"] = report["openexr_file"].startswith(USER)
package = sys.modules[MODULE]
report["package_file"] = os.path.realpath(package.__file__)
report["alias_while_enabled"] = sys.modules.get("bumpkit") is package
report["exr_writer_has_openexr"] = importlib.import_module(MODULE + ".addon.exr").have_openexr()
# `blender --command bumpkit` inside Blender: the commands the zip holds (no benches, no README tables)
parser = importlib.import_module(MODULE + ".addon.cli").build_parser()
report["cli_commands"] = sorted(next(a for a in parser._actions if a.choices and a.dest != "help").choices)
enabled = snapshot()
report["registered_while_enabled"] = diff(before, enabled)
bpy.ops.preferences.addon_disable(module=MODULE)
report["left_after_first_disable"] = diff(before, snapshot())
bpy.ops.preferences.addon_enable(module=MODULE)
report["enabled_again"] = MODULE in bpy.context.preferences.addons
report["same_as_first_enable"] = not diff(enabled, snapshot())
bpy.ops.preferences.addon_disable(module=MODULE)
report["left_after_second_disable"] = diff(before, snapshot())
report["disabled"] = MODULE not in bpy.context.preferences.addons
report["alias_after_disable"] = "bumpkit" in sys.modules


def restart():
    """What a new session sees: the saved preferences read back, every add-on disabled and enabled
    again around that (the add-on's module state does not carry its own memory over).

    The 4.2 bpy module crashes in ``wm.read_userpref`` (even on factory preferences), so there
    the read-back is played out: the add-on goes off, the library entries saved a moment ago come
    back as the preferences file would bring them, and the add-on goes on again, finding its
    library already listed, as in a new session."""
    bpy.ops.wm.save_userpref()
    if bpy.app.version >= (5, 0, 0):
        bpy.ops.wm.read_userpref()
        return
    saved = [(lib.name, lib.path) for lib in bpy.context.preferences.filepaths.asset_libraries]
    enabled = MODULE in bpy.context.preferences.addons
    if enabled:
        bpy.ops.preferences.addon_disable(module=MODULE)
    listed = {lib.path for lib in bpy.context.preferences.filepaths.asset_libraries}
    for name, path in saved:
        if path not in listed:
            bpy.context.preferences.filepaths.asset_libraries.new(name=name, directory=path)
    if enabled:
        bpy.ops.preferences.addon_enable(module=MODULE)


def libraries():
    return sorted(lib.name for lib in bpy.context.preferences.filepaths.asset_libraries)


exit_bpy_module = sys.modules[MODULE + ".addon.compat"].exit_bpy_module  # gone after the uninstall
bpy.ops.preferences.addon_enable(module=MODULE)
restart()
report["enabled_after_restart"] = MODULE in bpy.context.preferences.addons
report["libraries_after_restart"] = libraries()
bpy.ops.preferences.addon_disable(module=MODULE)
report["libraries_after_restart_and_disable"] = libraries()
restart()  # and what the saved preferences hold
report["libraries_saved_after_disable"] = libraries()
bpy.ops.preferences.addon_enable(module=MODULE)
restart()
installed = os.path.dirname(report["package_file"])  # <repository>/bumpkit
bpy.ops.extensions.package_uninstall(repo_directory=os.path.dirname(installed), pkg_id="bumpkit")
report["uninstalled"] = MODULE not in bpy.context.preferences.addons and not os.path.exists(installed)
report["libraries_after_restart_and_uninstall"] = libraries()
restart()
report["libraries_saved_after_uninstall"] = libraries()
report["libraries_before"] = before["asset_libraries"]
print("BUMPKIT-INSTALL " + json.dumps(report))
exit_bpy_module(0)
