"""Hurdle objects: a mesh of two posts and a bar, shaped by ``object.dog_gait_hurdle``.

The bar runs along the hurdle's local X, across the dog's path, its top at the hurdle's height
above the object's origin on the ground. Edit Height and Width in the Dog panel (or the
object's properties); the mesh follows, and moving the object moves the hurdle along the path.
"""

from __future__ import annotations

import bpy
import numpy as np

from .materials import plain_material

POST = 0.04          # m, a post's side
BAR = 0.03           # m, the bar's side
POST_RISE = 0.15     # m the posts stand above the bar
HURDLE_COLOUR = (0.85, 0.12, 0.10, 1.0)

# A unit box's corners and faces; each part of a hurdle is one box.
_CORNERS = np.array([[x, y, z] for z in (0.0, 1.0) for y in (0.0, 1.0) for x in (0.0, 1.0)], dtype=float)
_FACES = ((0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5))


def _vertices(height: float, width: float) -> np.ndarray:
    """(24, 3): the two posts and the bar, as boxes (low corner, size)."""
    top = max(height, BAR)
    post_height = top + POST_RISE
    boxes = (((-width / 2 - POST, -POST / 2, 0.0), (POST, POST, post_height)),
             ((width / 2, -POST / 2, 0.0), (POST, POST, post_height)),
             ((-width / 2, -BAR / 2, top - BAR), (width, BAR, BAR)))
    return np.concatenate([np.asarray(low) + _CORNERS * np.asarray(size) for low, size in boxes])


def add_hurdle(context, collection, location, height: float = 0.45, width: float = 1.2) -> bpy.types.Object:
    mesh = bpy.data.meshes.new("Hurdle")
    faces = [[corner + 8 * box for corner in face] for box in range(3) for face in _FACES]
    mesh.from_pydata(_vertices(height, width).tolist(), [], faces)
    mesh.materials.append(plain_material("DogGait Hurdle", HURDLE_COLOUR, roughness=0.5))
    hurdle = bpy.data.objects.new("Hurdle", mesh)
    hurdle.location = location
    collection.objects.link(hurdle)
    settings = hurdle.dog_gait_hurdle
    settings.is_hurdle = True
    settings["height"], settings["width"] = height, width     # no update: the mesh is made already
    return hurdle


def shape_hurdle(hurdle) -> None:
    """Move the hurdle's mesh to its settings' height and width."""
    settings = hurdle.dog_gait_hurdle
    mesh = hurdle.data
    if not settings.is_hurdle or mesh is None or len(mesh.vertices) != 24:
        return
    mesh.vertices.foreach_set("co", _vertices(settings.height, settings.width).astype(np.float32).ravel())
    mesh.update()
