# SPDX-License-Identifier: GPL-3.0-or-later
"""What the add-on registers with Blender, and the exact reverse on disable.

Each module in ``MODULES`` defines ``register()`` and ``unregister()``; they are registered in
order and unregistered in reverse, so disabling leaves nothing behind.
"""

import importlib
import sys

import bpy

from . import cli

MODULES = (  # registered in this order, unregistered in reverse
    ".ui",
    ".backend_follow",  # after .ui, which registers the materials' settings
    ".assets",
    ".saved_groups",
)

# Scene scripts say `from bumpkit import render`; in a user's Blender the extension lives at
# bl_ext.<repo>.bumpkit, so while enabled it also answers to "bumpkit" (unless that is taken).
_ALIAS = "bumpkit"

_cli_handle = None
_aliased = False


def _modules():
    return [importlib.import_module(name, __package__) for name in MODULES]


def _package():
    return sys.modules[__package__.rpartition(".")[0]]


def register():
    global _cli_handle, _aliased
    for module in _modules():
        module.register()
    _cli_handle = bpy.utils.register_cli_command("bumpkit", cli.blender_command)
    if _ALIAS not in sys.modules:
        sys.modules[_ALIAS] = _package()
        _aliased = True


def unregister():
    global _cli_handle, _aliased
    if _aliased and sys.modules.get(_ALIAS) is _package():
        del sys.modules[_ALIAS]
    _aliased = False
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    for module in reversed(_modules()):
        module.unregister()
