"""Shared fixtures. Core tests never import bpy; Blender tests import it through ``blender``."""

import os
import sys
import tempfile
from pathlib import Path

import pytest

sys.path[:0] = [str(Path(__file__).resolve().parents[1]), str(Path(__file__).resolve().parent)]

from support import ADDON_MODULE, REPO  # noqa: E402  (needs the path above)

# Blender reads and writes its user configuration under HOME: keep it away from the real one.
# This must happen before anything imports bpy.
_home = tempfile.mkdtemp(prefix="dog_gait_home_")
os.environ["HOME"] = _home
os.environ.setdefault("XDG_CONFIG_HOME", os.path.join(_home, ".config"))


@pytest.fixture(scope="session")
def dist_dir(tmp_path_factory):
    """The per-platform extension zips, built by ``make dist`` (Blender's own builder)."""
    import subprocess

    out = tmp_path_factory.mktemp("dist")
    subprocess.run(["make", "--no-print-directory", "dist", f"DIST_DIR={out}"], cwd=REPO, check=True,
                   stdout=subprocess.DEVNULL)
    return out


@pytest.fixture(scope="session")
def blender(dist_dir):
    """bpy with the linux-x64 extension zip installed and enabled, as a user would install it."""
    import bpy

    (zip_path,) = dist_dir.glob("*linux_x64.zip")
    result = bpy.ops.extensions.package_install_files(
        filepath=str(zip_path), repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}
    assert ADDON_MODULE in bpy.context.preferences.addons
    yield bpy
    # Blender 4.2 crashes at exit with the add-on still enabled.
    bpy.ops.preferences.addon_disable(module=ADDON_MODULE)


@pytest.fixture
def empty_scene(blender):
    blender.ops.wm.read_homefile(use_empty=True)
    return blender.context.scene


@pytest.fixture
def dog(empty_scene, blender):
    assert blender.ops.dog_gait.add_dog() == {"FINISHED"}
    return blender.context.active_object


def pytest_sessionfinish(session, exitstatus):
    session.config.stash[_STATUS] = int(exitstatus)


def pytest_unconfigure(config):
    """The bpy 4.2 module crashes at exit once Rigify has been enabled, even disabled again, after
    every test has run: end such a run with its own status instead of Blender's crash."""
    bpy = sys.modules.get("bpy")
    if bpy is not None and bpy.app.version < (4, 3, 0) and _RIGIFY_USED[0] and _STATUS in config.stash:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.stash[_STATUS])


_STATUS = pytest.StashKey[int]()
_RIGIFY_USED = [False]


@pytest.fixture
def rigify(blender):
    """Rigify enabled for one test (remembered, for the exit above)."""
    import addon_utils

    _RIGIFY_USED[0] = True
    addon_utils.enable("rigify", default_set=True)
    yield
    blender.ops.wm.read_homefile(use_empty=True)
    addon_utils.disable("rigify", default_set=True)
