"""The bpy layer: each module owns its classes and its register()/unregister()."""

from . import live, operators, panel, properties

_modules = (properties, operators, panel, live)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
