"""The layers of the suite, read from its source tree.

* Every package's ``package.xml`` declares what its code imports (and no suite package it
  does not import), so ``rosdep`` and colcon see the real dependency graph.
* The layers: ``snake_model`` is physics only (no ROS, no plotting, no command line);
  ``snake_sim`` and ``snake_controller`` are peers (neither imports the other); the
  application layer sits above them and nothing below imports it.
* Public APIs: no module imports a leading-underscore module or name from another module.
* No source file is over the size a reader can hold (about 900 lines).
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
PACKAGES = sorted(p.name for p in SRC.iterdir() if (p / "package.xml").is_file())

#: Top-level Python modules that are not ROS packages, and their rosdep keys.
PYTHON_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "numba": "python3-numba",
    "mcap": "python3-mcap",
    "zstandard": "python3-zstandard",
    "lz4": "python3-lz4",
    "rosbags": "python3-rosbags",
    "foxglove": "python3-foxglove-sdk",
    "foxglove_websocket": "python3-foxglove-websocket",
    "distributed": "python3-distributed",
    "faster_fifo": "python3-faster-fifo",
}
#: Imports that come with a ROS package under another name.
ROS_MODULES = {"rclpy": "rclpy", "ament_index_python": "ament_index_python",
               "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "builtin_interfaces"}
#: Longest source file [lines].
MAX_LINES = 900


def _sources(pkg: str) -> list[Path]:
    return sorted(p for p in (SRC / pkg / pkg).rglob("*.py"))


def _imports(path: Path) -> list[tuple[str, str | None, int]]:
    """(module, imported name or None, line) of every import in ``path`` (nested ones too)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = path.parent.relative_to(SRC / path.relative_to(SRC).parts[0]).as_posix()
    package = package.replace("/", ".")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, None, node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the file's package
                parts = package.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1])
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            out += [(module, alias.name, node.lineno) for alias in node.names]
    return out


def _declared(pkg: str) -> set[str]:
    root = ET.parse(SRC / pkg / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_export_depend")
    return {el.text.strip() for tag in tags for el in root.iter(tag) if el.text}


def _dependency_key(module: str) -> str | None:
    top = module.split(".")[0]
    if top in sys.stdlib_module_names or top == "__future__":
        return None
    if top in PYTHON_KEYS:
        return PYTHON_KEYS[top]
    if top in ROS_MODULES:
        return ROS_MODULES[top]
    return top  # ROS message packages and the suite's own packages: module name = package


@pytest.mark.parametrize("pkg", PACKAGES)
def test_package_xml_declares_every_import(pkg):
    needed: dict[str, str] = {}
    for path in _sources(pkg):
        for module, _, line in _imports(path):
            key = _dependency_key(module)
            if key is not None and key != pkg:
                needed.setdefault(key, f"{path.relative_to(ROOT)}:{line}")
    declared = _declared(pkg)
    missing = {k: where for k, where in needed.items() if k not in declared}
    assert not missing, f"{pkg}/package.xml does not declare {missing}"
    unused_suite = {d for d in declared if d in PACKAGES and d not in needed}
    assert not unused_suite, f"{pkg}/package.xml declares suite packages it never imports: " \
                             f"{sorted(unused_suite)}"


def _suite_imports(pkg: str) -> dict[str, list[str]]:
    """Top-level modules imported by ``pkg``: {module: [file:line, ...]}."""
    found: dict[str, list[str]] = {}
    for path in _sources(pkg):
        for module, _, line in _imports(path):
            found.setdefault(module.split(".")[0], []).append(f"{path.relative_to(ROOT)}:{line}")
    return found


def test_the_model_is_physics_only():
    found = _suite_imports("snake_model")
    banned = {"rclpy", "matplotlib", "argparse", "snake_sim", "snake_controller",
              "snake_msgs_py", "snake_bringup"}
    assert not {m: found[m] for m in banned & set(found)}
    assert not any(m.endswith("_msgs") or m == "builtin_interfaces" for m in found)


def test_simulator_and_controller_are_peers_and_the_application_is_on_top():
    assert "snake_sim" not in _suite_imports("snake_controller")
    assert "snake_controller" not in _suite_imports("snake_sim")
    apps = [p for p in PACKAGES if p not in
            {"snake_model", "snake_sim", "snake_controller", "snake_msgs_py"}]
    for pkg in ("snake_model", "snake_sim", "snake_controller", "snake_msgs_py"):
        imported = set(_suite_imports(pkg))
        assert not imported & set(apps), f"{pkg} imports the application layer"
    # the messages layer sits below both nodes' packages
    assert not {"snake_sim", "snake_controller"} & set(_suite_imports("snake_msgs_py"))


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC / path.relative_to(SRC).parts[0]).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _module_graph() -> dict[str, set[str]]:
    """Module -> the suite modules it imports (nested imports too; ``from pkg import mod``
    counts as importing ``pkg.mod`` when that is a module)."""
    modules = {_module_name(p): p for pkg in PACKAGES for p in _sources(pkg)}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for module, imported, _ in _imports(path):
            if imported and f"{module}.{imported}" in modules:
                deps.add(f"{module}.{imported}")
            elif module in modules:
                deps.add(module)
        deps.discard(name)
        # a package's __init__ re-exporting its modules is not a circle of theirs
        graph[name] = {d for d in deps if not name.startswith(d + ".")}
    return graph


def test_no_import_circle_between_modules():
    graph = _module_graph()
    done: set[str] = set()

    def visit(node: str, stack: list[str]) -> None:
        if node in stack:
            cycle = stack[stack.index(node):] + [node]
            raise AssertionError("import circle: " + " -> ".join(cycle))
        if node in done:
            return
        for dep in sorted(graph.get(node, ())):
            visit(dep, stack + [node])
        done.add(node)

    for module in sorted(graph):
        visit(module, [])


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def test_no_private_module_or_name_is_imported_from_another_module():
    offences = []
    for pkg in PACKAGES:
        for path in _sources(pkg):
            for module, name, line in _imports(path):
                if not module.split(".")[0].startswith("snake_"):
                    continue
                if any(_private(part) for part in module.split(".")) or (
                        name is not None and _private(name)):
                    offences.append(f"{path.relative_to(ROOT)}:{line}: {module} {name or ''}")
    assert not offences, "\n".join(offences)


def test_no_source_file_is_too_long():
    long = {str(p.relative_to(ROOT)): n for pkg in PACKAGES for p in _sources(pkg)
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"files over {MAX_LINES} lines: {long}"


def test_the_checks_see_what_they_check():
    """The scanners find the imports they look for (so the tests above cannot pass vacuously)."""
    assert set(PACKAGES) >= {"snake_model", "snake_sim", "snake_controller", "snake_msgs_py"}
    assert "numba" in _suite_imports("snake_model")
    assert "snake_model" in _suite_imports("snake_sim")
    core = SRC / "snake_controller" / "snake_controller" / "core.py"
    assert ("snake_controller.contract", "ControlOutput") in {(m, n) for m, n, _ in
                                                              _imports(core)}
    assert _private("_kernels") and not _private("__all__") and not _private("kernels")


def test_nothing_cites_a_file_outside_the_repository():
    """The code cites docs/*.md; reading notes kept outside the repository are not cited."""
    outside = ("NOTES.md", "ROS_NOTES", "NOTES erratum", "/work/", "../shared")
    cites = [f"{p.relative_to(ROOT)}:{i}" for pkg in PACKAGES for p in _sources(pkg)
             for i, line in enumerate(p.read_text().splitlines(), 1)
             if any(s in line for s in outside)]
    assert not cites, cites
