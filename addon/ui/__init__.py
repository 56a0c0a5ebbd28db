# SPDX-License-Identifier: GPL-3.0-or-later
"""The sidebar: the "Bumpkit" N-panel (Shader Editor and 3D Viewport) and its operators.

One module for ``registration.MODULES``: :func:`register` registers the operators, then the
panel; :func:`unregister` removes both in reverse. Features add their box to the panel with
:func:`bumpkit.addon.ui.panel.add_box`.
"""

import importlib

_PARTS = (".bake_patchmap", ".bake_normals", ".remove_unused", ".generators", ".add_menu", ".panel")  # operators before the panel that calls them


def _parts():
    return [importlib.import_module(name, __name__) for name in _PARTS]


def register():
    for part in _parts():
        part.register()


def unregister():
    for part in reversed(_parts()):
        part.unregister()
