"""The package's floor plan: src/vmc is in layers, and every import goes down (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "vmc"
APP = ROOT / "app"
# Bottom to top: a module may import its own layer and those below it, never one above.
LAYERS = ("core", "world", "beyond", "model", "io", "experiments")
TOP = ("__init__.py", "cli.py")
CLASS_LINES_MAX = 300  # a class a reader can hold in mind: past this, split it by what it does


def _modules() -> list[Path]:
    return sorted(SRC.rglob("*.py"))


def _layer(path: Path) -> str | None:
    """The layer a file of src/vmc belongs to (None for vmc/__init__ and vmc/cli: above them all)."""
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else None


def _imported_layers(path: Path) -> list[tuple[int, str]]:
    """(line, layer) of every vmc import in the file, at any depth (imports inside functions too)."""
    here = path.relative_to(SRC).parts[:-1]  # the package the file is in, below vmc
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the file's own package
                base = list(here[:len(here) - (node.level - 1)]) if node.level > 1 else list(here)
                if node.level - 1 > len(here):
                    raise AssertionError(f"{path}:{node.lineno} imports above vmc")
                target = base + (node.module.split(".") if node.module else [])
                names = [target] if node.module else [target + [a.name] for a in node.names]
            elif node.module and (node.module == "vmc" or node.module.startswith("vmc.")):
                target = node.module.split(".")[1:]
                names = [target] if target else [[a.name] for a in node.names]
            else:
                continue
            for name in names:
                if name and name[0] in LAYERS:
                    found.append((node.lineno, name[0]))
                elif name and name[0] in ("cli",):
                    found.append((node.lineno, "cli"))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "vmc" and len(parts) > 1 and parts[1] in LAYERS:
                    found.append((node.lineno, parts[1]))
    return found


def test_the_top_level_holds_only_the_faces_and_the_command():
    top = sorted(p.name for p in SRC.glob("*.py"))
    assert top == sorted(TOP)
    folders = sorted(p.name for p in SRC.iterdir() if p.is_dir() and p.name != "__pycache__")
    assert folders == sorted(LAYERS)
    for layer in LAYERS:
        face = SRC / layer / "__init__.py"
        assert face.is_file(), f"{layer} has no __init__"
        doc = ast.get_docstring(ast.parse(face.read_text()))
        assert doc and "May import" in doc, f"vmc.{layer}'s docstring must say what it may import"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_every_import_goes_down(path):
    layer = _layer(path)
    if layer is None:
        return  # vmc/__init__ and vmc/cli stand above every layer
    rank = LAYERS.index(layer)
    for line, imported in _imported_layers(path):
        assert imported != "cli", f"{path.name}:{line} imports the command line"
        assert LAYERS.index(imported) <= rank, (
            f"vmc.{layer} ({path.relative_to(SRC)}:{line}) imports vmc.{imported}, a layer above it")


def test_the_layers_docstrings_name_only_layers_below():
    """What each face says it may import is what the test above enforces."""
    for rank, layer in enumerate(LAYERS):
        doc = ast.get_docstring(ast.parse((SRC / layer / "__init__.py").read_text()))
        allowed = doc.split("May import:")[1]
        for other in LAYERS[rank + 1:]:
            assert f"vmc.{other}" not in allowed, f"vmc.{layer} says it may import vmc.{other}"


def test_the_public_names_stay_where_users_import_them():
    import vmc

    from vmc import Config, Learner, positioning_error  # noqa: F401 (the README's first line)
    for name in vmc.__all__:
        assert getattr(vmc, name) is not None
    from vmc.cli import main  # noqa: F401 (the `vmc` command's entry point)


def test_the_library_never_imports_the_app_or_viser():
    for path in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                for name in names:
                    assert not name.split(".")[0] in ("viser", "app"), f"{path.name} imports {name}"


def test_no_class_is_over_300_lines():
    """Rooms of a livable size, in the library and the app: a class that grows past the limit is
    split by responsibility (the panel's tabs, the session's commands), not left to grow."""
    too_long = []
    for path in sorted(SRC.rglob("*.py")) + sorted(APP.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ClassDef):
                lines = node.end_lineno - node.lineno + 1
                if lines > CLASS_LINES_MAX:
                    too_long.append(f"{path.relative_to(ROOT)}: {node.name} is {lines} lines")
    assert not too_long, f"classes over {CLASS_LINES_MAX} lines: " + "; ".join(too_long)


def test_every_package_folder_is_installed():
    """pyproject finds the packages: every folder of src/vmc and app/ with an __init__ is one."""
    import tomllib

    find = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert set(find["include"]) >= {"vmc", "vmc.*", "app", "app.*"} and set(find["where"]) == {"src", "."}
    for folder in (SRC, APP):
        for init in folder.rglob("__init__.py"):
            assert init.parent == folder or (init.parent.parent / "__init__.py").is_file(), init
