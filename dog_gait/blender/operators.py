"""Operators of the Dog panel."""

import bpy

from ..core.rigspec import RIGS_DIR, RigError, load_rig
from .rig_build import build_dog


_rig_item_cache = []  # Blender needs the enum strings kept alive by Python


def _rig_items(self, context):
    _rig_item_cache[:] = [
        (path.stem, path.stem.capitalize(), f"The rig in {path.name}") for path in sorted(RIGS_DIR.glob("*.toml"))
    ]
    return _rig_item_cache


class DOGGAIT_OT_add_dog(bpy.types.Operator):
    """Add a rigged dog with a polygon body, standing at the 3D cursor"""

    bl_idname = "dog_gait.add_dog"
    bl_label = "Add Dog"
    bl_options = {"REGISTER", "UNDO"}

    rig: bpy.props.EnumProperty(name="Rig", description="Which rig file to build", items=_rig_items)

    @classmethod
    def poll(cls, context):
        return context.mode == "OBJECT"

    def execute(self, context):
        try:
            rig = load_rig(self.rig or "labrador")
        except RigError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        cursor = context.scene.cursor.location
        rig_object = build_dog(context, rig, location=(cursor.x, cursor.y, 0.0))
        self.report({"INFO"}, f"Added {rig_object.name}: {rig.bone_count} bones from {rig.path.name}")
        return {"FINISHED"}


def _draw_add_menu(self, context):
    self.layout.operator(DOGGAIT_OT_add_dog.bl_idname, text="Dog", icon="OUTLINER_OB_ARMATURE")


classes = (DOGGAIT_OT_add_dog,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.VIEW3D_MT_armature_add.append(_draw_add_menu)


def unregister():
    bpy.types.VIEW3D_MT_armature_add.remove(_draw_add_menu)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
