"""Settings stored in the .blend: ``object.dog_gait`` on a dog's armature object,
``armature.dog_gait_map`` (which bone plays each joint) on its armature data, and
``object.dog_gait_hurdle`` on a hurdle."""

import math

import bpy

from ..core.course import ENGINE_RATE, ENGINE_RATE_RANGE
from . import live, scene

GAIT_ITEMS = (
    ("walk", "Walk", "Lateral-sequence walk, always two or three paws down"),
    ("trot", "Trot", "Diagonal pairs in step, with a short suspension"),
    ("pace", "Pace", "Lateral pairs in step"),
    ("gallop", "Gallop", "Rotary gallop, with a long suspension"),
)


def _changed(settings, context):
    live.refresh(settings.id_data, context.scene)


def _gait_changed(settings, context):
    # A new gait starts at its own period, as a course key without a period does.
    settings["period"] = scene.gait_period(settings.id_data, settings.gait, settings.period)
    live.refresh(settings.id_data, context.scene)


def _live_changed(settings, context):
    live.refresh(settings.id_data, context.scene, rest_when_off=True)


def _is_curve(settings, obj):
    return obj.type == "CURVE"


class DogGaitSettings(bpy.types.PropertyGroup):
    rig: bpy.props.StringProperty(
        name="Rig", default="",
        description="The rig file this dog was built from: a name under rigs/ or a path")
    gait: bpy.props.EnumProperty(
        name="Gait", items=GAIT_ITEMS, default="trot", update=_gait_changed,
        description="The measured gait the dog runs; changing it resets the period to the gait's own")
    alpha: bpy.props.FloatProperty(
        name="Joint Ratio", default=1.0, min=0.5, max=1.5, soft_min=0.7, soft_max=1.3, step=1,
        update=_changed, options={"ANIMATABLE"},
        description="Joint-angle change ratio alpha: every joint swings this many times its measured "
                    "range about its mean (1 reproduces the data); larger gives longer strides and higher steps")
    period: bpy.props.FloatProperty(
        name="Period", default=0.5, min=0.2, max=1.5, soft_min=0.36, soft_max=1.1, step=1, precision=3,
        unit="TIME_ABSOLUTE", update=_changed, options={"ANIMATABLE"},
        description="Seconds per stride: shorter is a faster cadence, and with the same joint ratio a "
                    "faster dog; each gait allows its own range")
    turn: bpy.props.FloatProperty(
        name="Turn", default=0.0, min=math.radians(-45.0), max=math.radians(45.0),
        soft_min=math.radians(-30.0), soft_max=math.radians(30.0), subtype="ANGLE", unit="ROTATION",
        update=_changed, options={"ANIMATABLE"},
        description="Heading change per stride, counter-clockwise seen from above: the legs twist "
                    "and each planted leg turns the body")
    engine_rate: bpy.props.IntProperty(
        name="Engine Rate", default=int(ENGINE_RATE), min=int(ENGINE_RATE_RANGE[0]), max=int(ENGINE_RATE_RANGE[1]),
        update=_changed, options=set(),
        description="Samples a second the motion is worked out at, whatever the scene's frame rate: the "
                    "frames sample one motion in time. Higher resolves touchdowns finer and costs more")
    live: bpy.props.BoolProperty(
        name="Live", default=False, update=_live_changed,
        description="Pose the dog from the simulation whenever the frame changes (playback, scrubbing, "
                    "renders)")
    course: bpy.props.PointerProperty(
        name="Course", type=bpy.types.Collection, update=_changed,
        description="The collection holding this dog's hurdles (Add Hurdle makes one)")
    path: bpy.props.PointerProperty(
        name="Path", type=bpy.types.Object, poll=_is_curve, update=_changed,
        description="A curve for the dog to follow on the ground: it starts at the curve's first point, facing "
                    "along it, and steers along it with the turning control (Turn is then the path's). Hurdles "
                    "stand across it, at their nearest point on it")
    start_frame: bpy.props.IntProperty(
        name="Start Frame", default=1, update=_changed,
        description="The frame at which the dog starts from where it stands")
    standing_start: bpy.props.BoolProperty(
        name="Standing Start", default=False, update=_changed, options=set(),
        description="The dog stands square on four paws for half a second, then starts into its gait over a "
                    "few strides; otherwise it starts already running")
    stand_at_end: bpy.props.BoolProperty(
        name="Stand at the End", default=False, update=_changed, options=set(),
        description="The dog slows to a stop and stands square: at the Path's end, or without a Path 1.5 s "
                    "before the scene's End; otherwise it runs on")
    baked_action: bpy.props.StringProperty(
        name="Baked Action", default="", description="The Action the last bake wrote")
    baked_signature: bpy.props.StringProperty(
        name="Baked Signature", default="", options={"HIDDEN"},
        description="What the dog's motion depended on when the last bake wrote it, hashed")


def _hurdle_changed(settings, context):
    from .hurdle_build import shape_hurdle

    shape_hurdle(settings.id_data)
    live.refresh_all(context.scene)


class DogGaitHurdle(bpy.types.PropertyGroup):
    is_hurdle: bpy.props.BoolProperty(name="Hurdle", default=False)
    height: bpy.props.FloatProperty(
        name="Height", default=0.45, min=0.0, max=1.0, unit="LENGTH", update=_hurdle_changed,
        description="Height of the bar above the ground; the planner sizes the jump over it")
    width: bpy.props.FloatProperty(
        name="Width", default=1.2, min=0.3, max=3.0, unit="LENGTH", update=_hurdle_changed,
        description="Length of the bar between its posts")


def _map_changed(joint, context):
    for obj in context.scene.objects:
        if obj.data == joint.id_data:
            live.refresh(obj, context.scene)


class DogGaitJoint(bpy.types.PropertyGroup):
    joint: bpy.props.StringProperty(name="Joint", description="A joint of the dog_gait rig")
    bone: bpy.props.StringProperty(
        name="Bone", update=_map_changed,
        description="The armature's bone that plays this joint (empty: none; optional joints may stay empty)")


class DogGaitBoneMap(bpy.types.PropertyGroup):
    joints: bpy.props.CollectionProperty(type=DogGaitJoint)
    active: bpy.props.IntProperty(name="Active Joint")


classes = (DogGaitSettings, DogGaitHurdle, DogGaitJoint, DogGaitBoneMap)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.dog_gait = bpy.props.PointerProperty(type=DogGaitSettings)
    bpy.types.Object.dog_gait_hurdle = bpy.props.PointerProperty(type=DogGaitHurdle)
    bpy.types.Armature.dog_gait_map = bpy.props.PointerProperty(type=DogGaitBoneMap)


def unregister():
    del bpy.types.Armature.dog_gait_map
    del bpy.types.Object.dog_gait_hurdle
    del bpy.types.Object.dog_gait
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
