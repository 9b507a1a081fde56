"""Per-object settings of a dog, stored in the .blend as ``object.dog_gait``."""

import bpy


class DogGaitSettings(bpy.types.PropertyGroup):
    rig: bpy.props.StringProperty(
        name="Rig",
        description="The rig file this dog was built from: a name under rigs/ or a path",
        default="",
    )


classes = (DogGaitSettings,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.dog_gait = bpy.props.PointerProperty(type=DogGaitSettings)


def unregister():
    del bpy.types.Object.dog_gait
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
