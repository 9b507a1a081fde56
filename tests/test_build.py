"""The build: what the extension zip ships, and the environments `make` keeps (issue 17)."""

import os
import shutil
import subprocess
import sys
import zipfile

from support import REPO

sys.path.insert(0, str(REPO / "tools"))
import check_dist  # noqa: E402  (tools/ is not a package)


def test_each_zip_ships_only_what_blender_needs(dist_dir):
    zips = sorted(dist_dir.glob("*.zip"))
    assert len(zips) == 4
    for path in zips:
        assert check_dist.unexpected(path) == [], path
        names = zipfile.ZipFile(path).namelist()
        assert "pytest.ini" not in names and not any("/." in name or name.startswith(".") for name in names)
        assert "dog_gait/core/simulation.py" in names and "LICENSE" in names


def test_the_dist_check_refuses_a_zip_with_anything_else_in_it(tmp_path, capsys):
    with zipfile.ZipFile(tmp_path / "dog_gait-0.1.0-linux_x64.zip", "w") as archive:
        for name in ("blender_manifest.toml", "__init__.py", "dog_gait/core/gait.py", "rigs/labrador.toml",
                     "pytest.ini", "wheels/.scipy-1.15.3", ".ruff_cache/CACHEDIR.TAG"):
            archive.writestr(name, "")
    assert check_dist.main([str(tmp_path)]) == 1
    err = capsys.readouterr().err
    assert [line.split("'")[1] for line in err.splitlines()] == ["pytest.ini", "wheels/.scipy-1.15.3",
                                                                 ".ruff_cache/CACHEDIR.TAG"]


def test_an_environment_linked_from_another_checkout_is_not_rebuilt(tmp_path):
    """A fresh clone's requirements files are newer than the linked environment's marker: the
    marker is for their contents, so `make` has nothing to do."""
    if not any((REPO / ".venv").glob(".installed-*")):
        subprocess.run(["make", "--no-print-directory", "setup"], cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    for name in ("Makefile", "requirements-dev.txt"):
        shutil.copy(REPO / name, tmp_path / name)
        os.utime(tmp_path / name)                    # newer than anything in the linked .venv
    (tmp_path / ".venv").symlink_to(REPO / ".venv")
    result = subprocess.run(["make", "-n", "--no-print-directory", "setup"], cwd=tmp_path, capture_output=True,
                            text=True)
    assert result.returncode == 0 and "pip install" not in result.stdout, result.stdout
