"""The "Dog" tab of the 3D viewport's sidebar."""

import bpy

from .operators import DOGGAIT_OT_add_dog


class DOGGAIT_PT_main(bpy.types.Panel):
    bl_idname = "DOGGAIT_PT_main"
    bl_label = "Dog Gait"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Dog"

    def draw(self, context):
        layout = self.layout
        layout.operator(DOGGAIT_OT_add_dog.bl_idname, icon="OUTLINER_OB_ARMATURE")
        obj = context.active_object
        if obj is not None and obj.type == "ARMATURE" and obj.dog_gait.rig:
            layout.label(text=f"Rig: {obj.dog_gait.rig}")


classes = (DOGGAIT_PT_main,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
