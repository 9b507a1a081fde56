"""The extension installed from its zip in headless Blender, and the dog it builds."""

import subprocess
import sys

import numpy as np
import pytest

from support import ADDON_MODULE, REPO, addon_module
from dog_gait.core.rigspec import load_rig
from dog_gait.core.skeleton import Skeleton

PLATFORMS = ("linux_x64", "macos_arm64", "macos_x64", "windows_x64")


def test_make_validate_passes():
    result = subprocess.run(["make", "--no-print-directory", "validate"], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_dist_builds_one_zip_per_platform_with_its_scipy(dist_dir):
    import zipfile

    zips = {path.name: path for path in dist_dir.glob("*.zip")}
    assert sorted(zips) == sorted(f"dog_gait-0.1.0-{p}.zip" for p in PLATFORMS)
    tags = {"linux_x64": "manylinux", "macos_arm64": "macosx_12_0_arm64",
            "macos_x64": "macosx_10_13_x86_64", "windows_x64": "win_amd64"}
    for platform, tag in tags.items():
        names = zipfile.ZipFile(zips[f"dog_gait-0.1.0-{platform}.zip"]).namelist()
        wheels = [n for n in names if n.endswith(".whl")]
        assert len(wheels) == 1 and tag in wheels[0] and "cp311" in wheels[0], (platform, wheels)
        assert "rigs/labrador.toml" in names and "blender_manifest.toml" in names
        assert not any(n.startswith(("tests/", ".ci/", "tools/", ".venv")) or n == "Makefile" for n in names)


def _addon_classes():
    layer = sys.modules[f"{ADDON_MODULE}.dog_gait.blender"]
    return [cls for module in layer._modules for cls in module.classes]


def test_enabled_addon_registers_its_classes(blender):
    classes = _addon_classes()
    assert {"DOGGAIT_OT_add_dog", "DOGGAIT_PT_main"} <= {cls.__name__ for cls in classes}
    assert all(cls.is_registered for cls in classes)
    assert hasattr(blender.ops.dog_gait, "add_dog")


def test_add_dog_builds_the_spec(dog):
    rig = load_rig("labrador")
    bones = dog.data.bones
    assert dog.type == "ARMATURE"
    assert [b.name for b in bones] == list(rig.names)
    assert sum(name.endswith(".L") for name in rig.names) == sum(name.endswith(".R") for name in rig.names) > 8
    for j, name in enumerate(rig.names):
        bone = bones[name]
        assert bone.length == pytest.approx(rig.length[j], abs=1e-5), name
        assert (bone.parent.name if bone.parent else "") == (rig.names[rig.parent[j]] if rig.parent[j] >= 0 else "")
    # Blender's bone frames are the core's (float32 storage allows a few 1e-5).
    rest = Skeleton(rig).rest
    for j, name in enumerate(rig.names):
        np.testing.assert_allclose(np.array(bones[name].matrix_local), rest[j], atol=1e-4, err_msg=name)


def _evaluated_vertices(bpy, mesh_object):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = mesh_object.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    evaluated.to_mesh_clear()
    matrix = np.array(mesh_object.matrix_world)
    co = co.reshape(-1, 3)
    return co @ matrix[:3, :3].T + matrix[:3, 3]


def test_body_stands_on_the_ground_and_deforms_with_the_bones(blender, dog):
    (body,) = [child for child in dog.children if child.type == "MESH"]
    assert body.modifiers[0].type == "ARMATURE" and body.modifiers[0].object == dog
    assert len(body.vertex_groups) == len(dog.data.bones)
    rest = _evaluated_vertices(blender, body)
    assert len(rest) > 2000
    assert rest[:, 2].min() == pytest.approx(0.0, abs=0.01)    # paws rest on the ground
    assert rest[:, 2].max() > 0.6 and np.ptp(rest[:, 1]) > 0.9  # head up, nose to tail

    from mathutils import Quaternion
    dog.pose.bones["humerus.L"].rotation_quaternion = Quaternion((1, 0, 0), np.radians(40))
    blender.context.view_layer.update()
    posed = _evaluated_vertices(blender, body)
    moved = np.linalg.norm(posed - rest, axis=1)
    assert moved.max() > 0.1
    # The left foreleg moves; the right foreleg and the hindquarters stay put.
    right_foreleg = (rest[:, 0] < -0.04) & (rest[:, 2] < 0.35) & (rest[:, 1] < 0)
    hindquarters = rest[:, 1] > 0.15
    assert moved[right_foreleg].max() < 1e-6 and moved[hindquarters].max() < 1e-6
    left_paw = (rest[:, 0] > 0.04) & (rest[:, 2] < 0.05) & (rest[:, 1] < 0)
    assert moved[left_paw].min() > 0.1


FOLDED_SHARE = 0.015    # of the body's faces, the most that may turn over at any pose of a jump


def test_the_body_bends_through_a_jump_without_folding_through_itself(blender, dog):
    """Issue 20, item 5: the body is skinned with Blender's own automatic weights (bone heat), so
    that at the take-off, the tucked flight and the deepest frames of the landing it bends
    without its skin turning over: a face whose normal points more than 90 degrees away from
    where its bone carries it has folded through the body. (The hand-made weights, a power of
    the distance to each bone, turned over up to 2.1 % of the faces on this jump, at the
    shoulders and flanks; bone heat turns over at most 1.3 %, behind the tucked stifles.)"""
    from dog_gait.core.course import parse_course
    from dog_gait.core.prepare import prepare
    from dog_gait.core.simulation import Simulation

    (body,) = [child for child in dog.children if child.type == "MESH"]
    weights = np.zeros((len(body.data.vertices), len(body.vertex_groups)))
    for vertex in body.data.vertices:
        for group in vertex.groups:
            weights[vertex.index, group.group] = group.weight
    assert (weights.sum(axis=1) > 0.0).all()                          # every vertex follows a bone
    simulation = Simulation(prepare(parse_course(
        {"fps": 24, "duration": 4.5, "gait": "trot", "hurdles": [{"distance": 5.0, "height": 0.45}]})))
    addon_module("bake").bake_simulation(dog, simulation, 1, 1, simulation.frame_count)
    faces = np.array([polygon.vertices[:3] for polygon in body.data.polygons])
    owner = [body.vertex_groups[int(group)].name for group in weights.argmax(axis=1)[faces[:, 0]]]

    def normals(points):
        return np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])

    rest = normals(np.array([vertex.co for vertex in body.data.vertices]))
    (takeoff, landing), = simulation.events()
    for frame in (takeoff, takeoff + 1, (takeoff + landing) // 2, landing, landing + 1, landing + 2, landing + 3):
        blender.context.scene.frame_set(int(frame) + 1)
        turns = {bone.name: np.array(bone.matrix)[:3, :3] @ np.linalg.inv(np.array(bone.bone.matrix_local)[:3, :3])
                 for bone in dog.pose.bones}
        carried = np.einsum("fab,fb->fa", np.stack([turns[name] for name in owner]), rest)
        posed = normals(_evaluated_vertices(blender, body))         # (the dog stands unturned)
        folded = (carried * posed).sum(axis=1) < 0.0
        assert folded.mean() <= FOLDED_SHARE, (int(frame), int(folded.sum()))


def test_rest_pose_can_be_posed_by_hand(blender, dog):
    pose_bone = dog.pose.bones["tibia.R"]
    assert pose_bone.rotation_mode == "QUATERNION"
    assert dog.data.bones["tibia.R"].use_deform
    assert dog.data.bones["tibia.R"].use_connect


def test_add_dog_is_in_the_add_armature_menu(blender):
    draw_functions = blender.types.VIEW3D_MT_armature_add._dyn_ui_initialize()
    assert any(getattr(f, "__module__", "").startswith(ADDON_MODULE) for f in draw_functions)


def _our_handlers(bpy):
    found = []
    for name in dir(bpy.app.handlers):
        handlers = getattr(bpy.app.handlers, name)
        if isinstance(handlers, list):
            found += [h for h in handlers if getattr(h, "__module__", "").startswith(ADDON_MODULE)]
    return found


def test_ten_enable_disable_cycles_leave_nothing_behind(blender):
    for _ in range(10):
        classes = _addon_classes()
        blender.ops.preferences.addon_disable(module=ADDON_MODULE)
        assert [cls.__name__ for cls in classes if cls.is_registered] == []
        assert _our_handlers(blender) == []
        assert not hasattr(blender.types.Object, "dog_gait")
        menu = blender.types.VIEW3D_MT_armature_add._dyn_ui_initialize()
        assert not any(getattr(f, "__module__", "").startswith(ADDON_MODULE) for f in menu)
        blender.ops.preferences.addon_enable(module=ADDON_MODULE)
        assert all(cls.is_registered for cls in _addon_classes())
    blender.ops.wm.read_homefile(use_empty=True)
    assert blender.ops.dog_gait.add_dog() == {"FINISHED"}

