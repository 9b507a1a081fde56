"""The core runs one way (issue 18): each module imports only the modules below it in the order
written here, so no import runs back up and the graph has no cycle; and none imports bpy."""

import ast
import subprocess
import sys

from support import REPO

CORE = REPO / "dog_gait" / "core"
# From the bottom: names and files; the rig, its skeleton and its gaits; the course file; the
# engine, from the frames' bookkeeping up to the simulation; the tables and the planner that run
# it, and the stage that resolves a course through them; then what reads, writes and retargets.
LAYERS = ["names", "files", "rigspec", "skeleton", "footfall", "gait", "timeline", "standing", "path", "course",
          "flight", "leg_ik", "jump", "placement", "joints", "body_frame", "legs", "corrections", "sampling",
          "simulation", "tables", "planner", "steering", "bends", "prepare",
          "retarget", "automap", "armature_pose", "readouts", "metrics", "bvh", "extract"]


def imports(module: str) -> set[str]:
    """The core modules that ``module`` imports, at the top or inside a function."""
    tree = ast.parse((CORE / f"{module}.py").read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                found |= {node.module} if node.module else {alias.name for alias in node.names}
            elif node.module and node.module.startswith("dog_gait.core."):
                found.add(node.module.split(".")[2])
        elif isinstance(node, ast.Import):
            found |= {alias.name.split(".")[2] for alias in node.names if alias.name.startswith("dog_gait.core.")}
    return {name.split(".")[0] for name in found}


def test_every_core_module_has_its_layer():
    modules = sorted(path.stem for path in CORE.glob("*.py") if path.stem != "__init__")
    assert sorted(LAYERS) == modules


def test_the_readme_and_the_architecture_name_every_module():
    layout = (REPO / "README.md").read_text().split("## Layout", 1)[1].split("\n## ", 1)[0]
    architecture = (REPO / "docs" / "architecture.md").read_text()
    for module in LAYERS:
        assert f"  {module}.py " in layout, f"the README's Layout does not list {module}.py"
        assert f"`{module}.py`" in architecture, f"docs/architecture.md does not place {module}.py"
    for path in sorted((REPO / "dog_gait" / "blender").glob("*.py")):
        assert path.name == "__init__.py" or f"  {path.name} " in layout, f"the Layout does not list {path.name}"


def test_the_core_imports_only_downwards():
    for n, module in enumerate(LAYERS):
        above = sorted(set(imports(module)) - set(LAYERS[:n]))
        assert not above, f"{module} imports {above}, which are not below it: {LAYERS}"


def test_the_core_never_imports_bpy():
    for module in LAYERS:
        tree = ast.parse((CORE / f"{module}.py").read_text())
        names = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names]
        names += [node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module]
        assert not any(name.split(".")[0] == "bpy" for name in names), module
    code = ("import sys; sys.path.insert(0, %r); " % str(REPO) + "; ".join(f"import dog_gait.core.{m}" for m in LAYERS)
            + "; assert 'bpy' not in sys.modules and 'mathutils' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_the_gait_files_are_the_generators():
    """tools/generate_gaits.py --check: the files are what the script makes, to their decimals."""
    result = subprocess.run([sys.executable, str(REPO / "tools" / "generate_gaits.py"), "--check"], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_a_gait_file_that_drifts_from_the_generator_fails_the_check(tmp_path, monkeypatch, capsys):
    """A number off by more than its last decimal, or an edited comment, is drift."""
    import importlib.util
    import shutil

    spec = importlib.util.spec_from_file_location("generate_gaits", REPO / "tools" / "generate_gaits.py")
    generator = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generator)
    made = generator.texts()
    monkeypatch.setattr(generator, "texts", lambda: made)     # generated once, checked four times
    kept = generator.OUT
    for n, change in enumerate([("period = 0.9  #", "period = 0.92  #"), ("a jump has no footfall", "a jump has a footfall")]):
        shutil.copytree(kept, tmp_path / str(n))
        monkeypatch.setattr(generator, "OUT", tmp_path / str(n))
        assert generator.main(["--check"]) == 0
        jump = generator.OUT / "jump.toml"
        assert change[0] in jump.read_text()
        jump.write_text(jump.read_text().replace(change[0], change[1]))
        capsys.readouterr()
        assert generator.main(["--check"]) == 1
        assert "jump.toml" in capsys.readouterr().err
