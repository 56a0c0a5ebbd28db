# SPDX-License-Identifier: GPL-3.0-or-later
"""``bumpkit.remove_unused`` ("Remove Unused Bumpkit Data"): the one place the artist's file
loses Bumpkit data, and only after a confirmation. Saving never removes anything."""

import bpy

from .. import generators as gen

CONFIRMATION = "Delete the Bumpkit node groups, OSL texts and baked images that nothing uses? Fake User keeps one."


class BUMPKIT_OT_remove_unused(bpy.types.Operator):
    """Delete Bumpkit node groups, OSL texts and baked images that nothing uses (Fake User keeps one)"""

    bl_idname = "bumpkit.remove_unused"
    bl_label = "Remove Unused Bumpkit Data"
    bl_options = {"REGISTER", "UNDO"}

    def invoke(self, context, event):
        return context.window_manager.invoke_confirm(self, event, title=self.bl_label, message=CONFIRMATION,
                                                     confirm_text="Delete", icon="WARNING")

    def execute(self, context):
        removed = gen.remove_unused()
        total = sum(removed.values())
        what = ", ".join(f"{n} {kind.replace('_', ' ')}" for kind, n in removed.items() if n) or "nothing"
        self.report({"INFO"}, f"Removed {what}" if total else "No unused Bumpkit data")
        return {"FINISHED"}


def register():
    bpy.utils.register_class(BUMPKIT_OT_remove_unused)


def unregister():
    bpy.utils.unregister_class(BUMPKIT_OT_remove_unused)
