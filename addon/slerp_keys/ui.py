"""Menu entries: Graph Editor and Dope Sheet Key menus, and 3D View Object >
Animation, which is also Pose > Animation (3.4 to 5.x draw the same menu there)."""
import bpy

from .operators import ANIM_OT_slerp_keys, ANIM_OT_slerp_keys_restore

MENUS = ("GRAPH_MT_key", "DOPESHEET_MT_key", "VIEW3D_MT_object_animation")


def menu_entry(self, context):
    self.layout.separator()
    self.layout.operator(ANIM_OT_slerp_keys.bl_idname, icon='IPO_BEZIER')
    self.layout.operator(ANIM_OT_slerp_keys_restore.bl_idname, icon='LOOP_BACK')


def _menus():
    for name in MENUS:
        menu = getattr(bpy.types, name, None)
        if menu is not None:
            yield menu


def register():
    for menu in _menus():
        menu.remove(menu_entry)   # never twice, even if a previous unregister failed
        menu.append(menu_entry)


def unregister():
    for menu in _menus():
        menu.remove(menu_entry)
