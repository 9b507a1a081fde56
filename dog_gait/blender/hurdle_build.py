"""Hurdle objects: a mesh of two posts and a bar, shaped by ``object.dog_gait_hurdle``.

The bar runs along the hurdle's local X, across the dog's path, its top at the hurdle's height
above the object's origin on the ground. Edit Height and Width in the Dog panel (or the
object's properties); the mesh follows, and moving the object moves the hurdle along the path.
The dog jumps the hurdle as it is drawn: the bar measured in the scene (:func:`bar_points`), so
that the object's scale, rotation and parents count as they do in the viewport.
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
_VERTEX_COUNT = 24           # two posts and the bar, 8 corners each
_BAR = slice(16, 24)         # the bar's corners, after the posts'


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
    if not settings.is_hurdle or mesh is None or len(mesh.vertices) != _VERTEX_COUNT:
        return
    mesh.vertices.foreach_set("co", _vertices(settings.height, settings.width).astype(np.float32).ravel())
    mesh.update()


def bar_points(hurdle) -> np.ndarray:
    """(N, 3) the hurdle's bar in its object's own space: the bar's corners of a mesh that Add
    Hurdle made, else the corners of the object's bounding box (a hurdle of the user's own)."""
    mesh = hurdle.data if hurdle.type == "MESH" else None
    if mesh is not None and len(mesh.vertices) == _VERTEX_COUNT:
        corners = np.empty(3 * _VERTEX_COUNT, dtype=np.float32)
        mesh.vertices.foreach_get("co", corners)
        return corners.reshape(-1, 3)[_BAR].astype(float)
    return np.array([tuple(corner) for corner in hurdle.bound_box], dtype=float)


def drawn(hurdle, matrix) -> tuple[np.ndarray, float, float]:
    """(centre (3,), height, width) of the hurdle's bar as drawn, in the space that ``matrix``
    (4, 4) takes its object's space to: where the bar's middle is, how high its top stands above
    that space's z = 0, and how long it is along its own axis."""
    matrix = np.asarray(matrix, dtype=float)
    bar = bar_points(hurdle) @ matrix[:3, :3].T + matrix[:3, 3]
    along = matrix[:3, 0] / max(np.linalg.norm(matrix[:3, 0]), 1e-12)
    return bar.mean(axis=0), float(bar[:, 2].max()), float(np.ptp(bar @ along))
