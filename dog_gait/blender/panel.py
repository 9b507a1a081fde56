"""The "Dog" tab of the 3D viewport's sidebar."""

import bpy
from ..core.names import REQUIRED
from ..core.readouts import readouts as course_readouts
from . import cache
from .hurdle_build import BAR, drawn
from .operators import (
    PRESETS, DOGGAIT_OT_add_dog, DOGGAIT_OT_add_hurdle, DOGGAIT_OT_auto_map, DOGGAIT_OT_bake, DOGGAIT_OT_extract_gait,
    DOGGAIT_OT_preset, dog_problem)


def readouts(obj, scene) -> dict:
    """What the panel reports of the dog at the current frame: its stride (m) and speed (m/s),
    the next hurdle ahead and how far before it the dog takes off, or the course's problem (a
    panel lets no exception out: a fault of ours is reported as the problem)."""
    try:
        return _readouts(obj, scene)
    except Exception as exc:
        return {"error": cache.failure(obj, exc)}


def _readouts(obj, scene) -> dict:
    made = cache.entry(obj, scene)
    if made.simulation is None:
        return {"error": made.error}
    return course_readouts(made.simulation, scene.frame_current - made.start_frame, made.hurdles)


class _DogTab:
    """In the 3D viewport's sidebar, under the "Dog" tab."""

    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Dog"


class DOGGAIT_PT_main(_DogTab, bpy.types.Panel):
    bl_idname = "DOGGAIT_PT_main"
    bl_label = "Dog Gait"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is None or obj.type == "ARMATURE"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.operator(DOGGAIT_OT_add_dog.bl_idname, icon="OUTLINER_OB_ARMATURE")
        obj = context.active_object
        problem = dog_problem(obj)
        if problem:
            for line in _wrapped(problem):
                layout.label(text=line, icon="INFO")
            return
        settings = obj.dog_gait
        layout.prop(settings, "live", toggle=True, icon="PLAY")
        layout.prop(settings, "gait")
        presets = layout.row(align=True)
        for key in PRESETS:
            presets.operator(DOGGAIT_OT_preset.bl_idname, text=key.capitalize()).preset = key
        column = layout.column(align=True)
        column.prop(settings, "alpha", slider=True)
        column.prop(settings, "period", slider=True)
        turn = column.row()
        turn.enabled = settings.path is None           # a Path sets the turn
        turn.prop(settings, "turn", slider=True)
        layout.prop(settings, "start_frame")
        ends = layout.row(align=True)
        ends.prop(settings, "standing_start", toggle=True)
        ends.prop(settings, "stand_at_end", toggle=True)
        layout.prop(settings, "engine_rate")
        layout.prop(settings, "course")
        layout.prop(settings, "path")

        figures = readouts(obj, context.scene)
        box = layout.box()
        if "error" in figures:
            for line in _wrapped(figures["error"]):
                box.label(text=line, icon="ERROR")
        else:
            box.label(text=f"Stride {figures['stride']:.2f} m   Speed {figures['speed']:.2f} m/s")
            if "next" in figures:
                name, ahead = figures["next"]
                box.label(text=f"Next hurdle: {name}, {ahead:.2f} m ahead")
                if "takeoff" in figures:
                    box.label(text=f"Take-off {figures['takeoff']:.2f} m before it")
            else:
                box.label(text="No hurdle ahead")

        row = layout.row(align=True)
        row.operator(DOGGAIT_OT_add_hurdle.bl_idname, icon="MESH_CUBE")
        row.operator(DOGGAIT_OT_bake.bl_idname, icon="ACTION")
        baked = bake_note(obj, context.scene)
        if baked is not None:
            for line in _wrapped(baked[0]):
                layout.label(text=line, icon=baked[1])


def bake_note(obj, scene):
    """(text, icon) the panel says of the dog's last bake, or None: the Action it wrote, and
    whether a setting, a keyframe, the Path or a hurdle has changed since (the bake then plays
    the motion as it was; a panel lets no exception out)."""
    try:
        name = obj.dog_gait.baked_action
        if not name or name not in bpy.data.actions:
            return None
        if cache.entry(obj, scene).signature.hex() != obj.dog_gait.baked_signature:
            return (f"Action '{name}' was baked before the last change: Bake again to keep it to the dog's "
                    f"motion", "ERROR")
        return f"Baked into Action '{name}'", "CHECKMARK"
    except Exception as exc:
        return cache.failure(obj, exc), "ERROR"


def _wrapped(text: str, width: int = 48):
    """The message in lines of about ``width`` characters, for a narrow sidebar."""
    lines, line = [], ""
    for word in text.split():
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + ([line] if line else [])


class DOGGAIT_PT_hurdle(_DogTab, bpy.types.Panel):
    bl_idname = "DOGGAIT_PT_hurdle"
    bl_label = "Hurdle"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.dog_gait_hurdle.is_hurdle

    def draw(self, context):
        hurdle = context.active_object
        settings = hurdle.dog_gait_hurdle
        self.layout.prop(settings, "height")
        self.layout.prop(settings, "width")
        # The dog jumps the bar as drawn: say so where the object's scale makes it another size.
        _, height, width = drawn(hurdle, hurdle.matrix_world)
        if abs(height - max(settings.height, BAR)) > 1e-3 or abs(width - settings.width) > 1e-3:
            self.layout.label(text=f"As drawn: {height:.2f} m high, {width:.2f} m wide", icon="INFO")


class DOGGAIT_UL_bone_map(bpy.types.UIList):
    """Each joint of the dog and the armature bone that plays it."""

    def draw_item(self, context, layout, data, item, icon, active_data, active_propname, index):
        required = item.joint in REQUIRED
        row = layout.row(align=True)
        row.alert = required and not item.bone
        row.label(text=item.joint + (" *" if required else ""), icon="BONE_DATA" if item.bone else "DOT")
        row.prop_search(item, "bone", data.id_data, "bones", text="")


class DOGGAIT_PT_bone_map(_DogTab, bpy.types.Panel):
    """Which bone of the armature plays each joint (* required)."""

    bl_idname = "DOGGAIT_PT_bone_map"
    bl_label = "Bone Map"
    bl_parent_id = "DOGGAIT_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "ARMATURE"

    def draw(self, context):
        layout = self.layout
        bone_map = context.active_object.data.dog_gait_map
        layout.operator(DOGGAIT_OT_auto_map.bl_idname, icon="BONE_DATA")
        if bone_map.joints:
            layout.template_list("DOGGAIT_UL_bone_map", "", bone_map, "joints", bone_map, "active", rows=8)
        # The armature's own Action, measured into a gait file through this map.
        layout.operator(DOGGAIT_OT_extract_gait.bl_idname, icon="ACTION")


classes = (DOGGAIT_PT_main, DOGGAIT_UL_bone_map, DOGGAIT_PT_bone_map, DOGGAIT_PT_hurdle)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
