# SPDX-License-Identifier: GPL-3.0-or-later
"""dog_gait: procedural dog locomotion for Blender. This module only registers the add-on."""

from .dog_gait import blender


def register():
    blender.register()


def unregister():
    blender.unregister()
