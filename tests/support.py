"""Constants shared by the tests and conftest.py."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ADDON_MODULE = "bl_ext.user_default.dog_gait"
