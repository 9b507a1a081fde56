"""Check that each extension zip holds only what Blender needs: ``make dist`` runs this after the
build and fails when anything else slipped in (a test configuration, a cache, a stamp file).

    python tools/check_dist.py DIST_DIR
"""

from __future__ import annotations

import re
import sys
import zipfile
from pathlib import Path

# What the extension is made of: its manifest, the module Blender registers, the license, the
# package, the rig and gait data, and the platform's scipy wheel.
SHIPPED = (
    r"blender_manifest\.toml",
    r"__init__\.py",
    r"LICENSE",
    r"dog_gait/(?:[a-z_]+/)*[a-z_]+\.py",
    r"rigs/(?:[A-Za-z0-9_-]+/)*[A-Za-z0-9_-]+\.toml",
    r"wheels/scipy-[0-9.]+-cp311-cp311-[A-Za-z0-9_.]+\.whl",
)
_SHIPPED = re.compile("|".join(f"(?:{pattern})" for pattern in SHIPPED))


def unexpected(zip_path: Path) -> list[str]:
    """The files of ``zip_path`` that the extension does not ship."""
    with zipfile.ZipFile(zip_path) as archive:
        return [name for name in archive.namelist() if not name.endswith("/") and not _SHIPPED.fullmatch(name)]


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: python tools/check_dist.py DIST_DIR", file=sys.stderr)
        return 2
    zips = sorted(Path(argv[0]).glob("*.zip"))
    if not zips:
        print(f"check_dist: no extension zips in {argv[0]}", file=sys.stderr)
        return 1
    bad = [(path, name) for path in zips for name in unexpected(path)]
    for path, name in bad:
        print(f"check_dist: {path}: '{name}' is not part of the extension (see SHIPPED in {__file__})",
              file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
