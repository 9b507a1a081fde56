"""Render a course headless: a scene built from the course file (ground, hurdles, the dog, a
camera following it from the side, lights), the motion baked into an Action, the scene saved,
PNG frames and an MP4 through Blender's own FFmpeg, a contact sheet, a jump strip and a footfall
diagram.

Runs in the bpy module (``python -m dog_gait render``) or inside Blender
(``blender -b --python-expr ... -- render ...``)."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from ..core.footfall import footfall_diagram
from ..core.path import heading_of
from .bake import assign_new_action, bake_simulation, write_keys
from .hurdle_build import add_hurdle
from .materials import plain_material
from .rig_build import build_dog

CAMERA_DISTANCE = 3.6      # m to the side of the dog's path
CAMERA_HEIGHT = 0.7        # m
CAMERA_LENS = 35.0         # mm
CAMERA_SMOOTHING = 1.0     # s either side of a frame over which the camera averages the dog's travel
CAMERA_TURNING = 2.0       # s either side over which it averages the travel it turns with
CAMERA_MOVING = 0.2        # m/s: the smoothed travel slower than this gives the camera no direction
WORKBENCH_AA = "5"         # Workbench's anti-aliasing samples (its default 8 takes 1.7 times as long)
GROUND_COLOUR = (0.35, 0.45, 0.30, 1.0)
SHEET_FRAMES = 12
SHEET_COLUMNS = 4
SHEET_SHRINK = 2          # the contact sheet's frames at half the render's size
STRIP_COLUMNS = 6         # the jump strip's frames a row
STRIP_STEP = 1.0 / 12.0   # s between the jump strip's frames: every second frame at 24 fps


def engine_id(engine: str) -> str:
    if engine == "workbench":
        return "BLENDER_WORKBENCH"
    if engine == "cycles":
        return "CYCLES"
    return "BLENDER_EEVEE" if bpy.app.version >= (5, 0, 0) else "BLENDER_EEVEE_NEXT"


def build_scene(simulation, progress=print):
    """A new scene for a simulated course; returns (scene, dog)."""
    course = simulation.course
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = int(round(course.fps)), round(course.fps) / course.fps
    scene.frame_start, scene.frame_end = 1, course.frame_count

    motion_com = np.stack([simulation.pose(f).com for f in range(course.frame_count)])

    dog = build_dog(bpy.context, course.rig)
    # The course's start and heading place the armature; the motion is in the course's world.
    progress("render: baking")
    action = bake_simulation(dog, simulation, 1, 1, course.frame_count)
    progress(f"render: baked into Action '{action.name}'")

    for x, y, height, heading, width in simulation.hurdles():
        hurdle = add_hurdle(bpy.context, scene.collection, (x, y, 0.0), height=height, width=width)
        hurdle.rotation_euler.z = np.radians(heading)

    _ground(scene, motion_com)
    _camera(scene, motion_com, course.fps)
    _lights(scene)
    return scene, dog


def _ground(scene, com):
    centre = 0.5 * (com[:, :2].min(axis=0) + com[:, :2].max(axis=0))
    size = float(np.ptp(com[:, :2], axis=0).max()) + 30.0
    bpy.ops.mesh.primitive_plane_add(size=size, location=(centre[0], centre[1], 0.0))
    ground = bpy.context.active_object
    ground.name = "Ground"
    ground.data.materials.append(plain_material("DogGait Ground", GROUND_COLOUR, roughness=1.0))


def _camera(scene, com, fps):
    """A camera beside the path at a fixed height, following the dog's smoothed travel and
    turning with it, so that along a path that bends the dog stays in frame, side on."""
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    camera.data.lens = CAMERA_LENS
    scene.collection.objects.link(camera)
    scene.camera = camera
    smooth = _smoothed(com[:, :2], CAMERA_SMOOTHING * fps)
    heading = _travel_heading(_smoothed(com[:, :2], CAMERA_TURNING * fps), fps)
    side = np.stack([np.cos(heading), np.sin(heading)], axis=1)     # to the dog's left (+X at heading 0)
    frames = np.arange(1, len(com) + 1, dtype=np.float32)
    animation = camera.animation_data_create()
    action = bpy.data.actions.new("Camera Follow")
    fcurves = assign_new_action(camera, animation, action)
    positions = np.column_stack([smooth + CAMERA_DISTANCE * side, np.full(len(com), CAMERA_HEIGHT)])
    rotations = np.column_stack([np.full(len(com), np.pi / 2), np.zeros(len(com)), heading + np.pi / 2])
    for axis in range(3):
        write_keys(fcurves.new("location", index=axis), frames, positions[:, axis])
        write_keys(fcurves.new("rotation_euler", index=axis), frames, rotations[:, axis])


def _smoothed(track, half_window):
    """``track`` (F, 2) averaged over ``half_window`` samples either side of each, held at its ends."""
    half = max(1, int(round(half_window)))
    padded = np.pad(track, ((half, half), (0, 0)), mode="edge")
    kernel = np.ones(2 * half + 1) / (2 * half + 1)
    return np.stack([np.convolve(padded[:, axis], kernel, mode="valid") for axis in (0, 1)], axis=1)


def _travel_heading(track, fps):
    """(F,) radians, unwrapped (0 faces -Y): the direction ``track`` (F, 2) travels in at each
    frame; where it hardly moves (a dog standing) the nearest frame's that moves, or 0 if none."""
    velocity = np.gradient(track, axis=0) * fps if len(track) > 1 else np.zeros_like(track)
    moving = np.flatnonzero(np.linalg.norm(velocity, axis=1) > CAMERA_MOVING)
    if not moving.size:
        return np.zeros(len(track))
    heading = np.unwrap(heading_of(velocity[moving]))
    return np.interp(np.arange(len(track)), moving, heading)


def _lights(scene):
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    sun.rotation_euler = (np.radians(40.0), 0.0, np.radians(30.0))
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("Sky")
    world.color = (0.55, 0.70, 0.90)
    scene.world = world


def render(simulation, out_dir, stem, engine="workbench", frames=None, resolution=(640, 360), samples=16,
           progress=print) -> dict:
    """Render a simulated course into ``out_dir`` (files named after ``stem``, the course's);
    returns the paths written. ``frames`` (first, last), 1 to the course's frame count, are
    the caller's to check, as the folder is (the command line checks them before it loads bpy)."""
    out = Path(out_dir)
    (out / "frames").mkdir(parents=True, exist_ok=True)
    scene, dog = build_scene(simulation, progress)
    first, last = frames or (scene.frame_start, scene.frame_end)
    scene.frame_start, scene.frame_end = first, last
    scene.render.engine = engine_id(engine)
    scene.display.render_aa = WORKBENCH_AA
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    if engine == "cycles":
        scene.cycles.device = "CPU"
        scene.cycles.samples = samples
    elif engine == "eevee":
        scene.eevee.taa_render_samples = samples
    scene.render.image_settings.file_format = "PNG"
    written = {"blend": out / f"{stem}.blend"}
    bpy.ops.wm.save_as_mainfile(filepath=str(written["blend"]))
    pngs = []
    for n, frame in enumerate(range(first, last + 1)):
        scene.frame_set(frame)
        scene.render.filepath = str(out / "frames" / f"{frame:05d}.png")
        bpy.ops.render.render(write_still=True)
        pngs.append(scene.render.filepath)
        progress(f"render: frame {frame} ({n + 1}/{last - first + 1})")
    written["frames"] = pngs
    written["mp4"] = encode_mp4(pngs, out / f"{stem}.mp4", scene.render.fps, scene.render.fps_base, resolution)
    motion = simulation.run()
    chosen = sheet_frames(motion["jumps"], simulation.fps, first, last)
    written["contact_sheet"] = contact_sheet([pngs[f - first] for f in chosen], out / "contact_sheet.png")
    strip = strip_frames(motion, first, last)
    if strip:
        written["jump_strip"] = contact_sheet([pngs[f - first] for f in strip], out / "jump_strip.png",
                                              columns=STRIP_COLUMNS)
    image = footfall_diagram(motion["contact"], simulation.fps, motion["jumps"])
    written["gait_diagram"] = save_png(image, out / "gait_diagram.png")
    progress(f"render: wrote {', '.join(str(p) for k, p in written.items() if k != 'frames')}")
    return written


def encode_mp4(pngs, path, fps, fps_base, resolution) -> Path:
    """The PNG frames as an H.264 MP4, through the FFmpeg built into Blender's sequencer."""
    scene = bpy.data.scenes.new("Encode")
    scene.render.fps, scene.render.fps_base = fps, fps_base
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    editor = scene.sequence_editor_create()
    strips = editor.strips if hasattr(editor, "strips") else editor.sequences
    strip = strips.new_image("Frames", pngs[0], channel=1, frame_start=1)
    for png in pngs[1:]:
        strip.elements.append(Path(png).name)
    scene.frame_start, scene.frame_end = 1, len(pngs)
    settings = scene.render.image_settings
    if hasattr(settings, "media_type"):          # Blender 5.0 sorts formats by media type
        settings.media_type = "VIDEO"
    settings.file_format = "FFMPEG"
    scene.render.ffmpeg.format = "MPEG4"
    scene.render.ffmpeg.codec = "H264"
    scene.render.ffmpeg.constant_rate_factor = "MEDIUM"
    scene.render.filepath = str(path)
    scene.render.use_file_extension = False
    bpy.ops.render.render(animation=True, scene=scene.name)
    bpy.data.scenes.remove(scene)
    return Path(path)


def read_png(path) -> np.ndarray:
    """(H, W, 4) float RGBA, row 0 at the top."""
    image = bpy.data.images.load(str(path), check_existing=False)
    width, height = image.size
    pixels = np.empty(width * height * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    bpy.data.images.remove(image)
    return pixels.reshape(height, width, 4)[::-1]


def save_png(pixels: np.ndarray, path) -> Path:
    """Write (H, W, 4) RGBA, row 0 at the top, as a PNG."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.new(Path(path).stem, width, height, alpha=True)
    image.pixels.foreach_set(np.ascontiguousarray(pixels[::-1], dtype=np.float32).ravel())
    image.filepath_raw = str(path)
    image.file_format = "PNG"
    image.save()
    bpy.data.images.remove(image)
    return Path(path)


def sheet_frames(jumps, fps, first, last, count=SHEET_FRAMES) -> list:
    """About ``count`` scene frames within ``first``..``last``: the approach, then each jump's
    take-off, top of the flight and touchdown."""
    around = []
    for takeoff, touchdown in jumps:
        around += [int(round(t * fps)) + 1 for t in (takeoff, 0.5 * (takeoff + touchdown), touchdown)]
    around = [f for f in around if first <= f <= last][: count - 3]
    before = around[0] if around else last
    approach = np.linspace(first, max(first, before - 6), count - len(around)).round().astype(int).tolist()
    return sorted(set(approach + around))


def strip_frames(motion, first, last) -> list:
    """The scene frames within ``first``..``last``, ``STRIP_STEP`` apart, of one jump of
    ``motion`` (the one over the highest bar, or the first jump of a course without hurdles),
    from a stride before its take-off to a stride after its touchdown: the gather, the turn in
    the air and the landing."""
    jumps, bars, fps = motion["jumps"], motion["hurdles"][:, 2], float(motion["fps"])
    if not len(jumps):
        return []
    takeoff, touchdown = jumps[int(np.argmax(bars)) if len(bars) == len(jumps) else 0]
    stride = float(motion["period"][min(int(takeoff * fps), len(motion["period"]) - 1)])
    instants = np.arange(takeoff - stride, touchdown + stride + 1e-9, STRIP_STEP)
    return [f for f in dict.fromkeys(int(round(t * fps)) + 1 for t in instants) if first <= f <= last]


def contact_sheet(pngs, path, columns=SHEET_COLUMNS, shrink=SHEET_SHRINK) -> Path:
    """The frames in a grid, each shrunk ``shrink`` times (pixels averaged)."""
    tiles = [read_png(png) for png in pngs]
    height, width = (size // shrink * shrink for size in tiles[0].shape[:2])
    tiles = [tile[:height, :width].reshape(height // shrink, shrink, width // shrink, shrink, 4).mean(axis=(1, 3))
             for tile in tiles]
    height, width = tiles[0].shape[:2]
    rows = -(-len(tiles) // columns)
    sheet = np.ones((rows * height, columns * width, 4), dtype=np.float32)
    for n, tile in enumerate(tiles):
        r, c = divmod(n, columns)
        sheet[r * height:(r + 1) * height, c * width:(c + 1) * width] = tile
    return save_png(sheet, path)
