"""The layers of the suite, read from its source tree.

* Every package's ``package.xml`` declares what its code imports (and no suite package it
  does not import), so ``rosdep`` and colcon see the real dependency graph.
* The layers: ``snake_model`` is physics only (no ROS, no plotting, no command line);
  ``snake_sim`` and ``snake_controller`` are peers (neither imports the other); the
  application layer (the offline study ``snake_study`` beside the start-up
  ``snake_bringup``) sits above them and nothing below imports it; the study imports neither
  the start-up package nor ROS.
* Public APIs: no module imports a leading-underscore module or name from another module.
* No source file is over the size a reader can hold (about 900 lines), and no function over
  100 lines except a numba kernel that says in a comment why it is kept whole.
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
    "gymnasium": "python3-gymnasium",
}
#: Imports that come with a ROS package under another name.
ROS_MODULES = {"rclpy": "rclpy", "ament_index_python": "ament_index_python",
               "rcl_interfaces": "rcl_interfaces", "builtin_interfaces": "builtin_interfaces"}
#: Longest source file [lines].
MAX_LINES = 900
#: Longest function [lines, from its ``def`` line to its last line; decorators not counted].
MAX_FUNCTION_LINES = 100
#: Functions allowed over MAX_FUNCTION_LINES for good, with the reason: ``"file.py:qualified
#: name"`` -> reason. A numba kernel (@njit / @jit) needs no entry: the comment above its
#: decorators gives the reason instead.
LONG_FUNCTIONS_ALLOWED: dict[str, str] = {}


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
    banned = {"rclpy", "matplotlib", "argparse"} | (set(PACKAGES) - {"snake_model"})
    assert not {m: found[m] for m in banned & set(found)}
    assert not any(m.endswith("_msgs") or m == "builtin_interfaces" for m in found)


def test_simulator_and_controller_are_peers_and_the_application_is_on_top():
    assert "snake_sim" not in _suite_imports("snake_controller")
    assert "snake_controller" not in _suite_imports("snake_sim")
    lower = ("snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit", "snake_sim",
             "snake_controller")
    above = {"snake_tools", "snake_study", "snake_bringup"}
    assert above <= set(PACKAGES)
    for pkg in lower:
        imported = set(_suite_imports(pkg))
        assert not imported & above, f"{pkg} imports the tools or the application layer"
    # the message layer, the bag library and the node kit sit below both nodes' packages
    for pkg in ("snake_bag", "snake_msgs_py", "snake_node_kit"):
        assert not {"snake_sim", "snake_controller"} & set(_suite_imports(pkg)), pkg
    # the tools do not import the application layer
    assert not {"snake_study", "snake_bringup"} & set(_suite_imports("snake_tools"))


def test_the_study_imports_neither_the_start_up_nor_ros():
    """snake_study (experiment, report, figures, maps, sweeps) sits beside snake_bringup: it
    imports no module of it, no rclpy and no ROS message package, not even through another
    suite package (the tools, which are ROS nodes, are not reached either)."""
    found = _suite_imports("snake_study")
    assert not {"snake_bringup", "snake_tools"} & set(found), found
    study = [_module_name(p) for p in _sources("snake_study")]
    seen, ros = _ros_reached(study)
    assert not ros, f"snake_study reaches ROS imports: {ros}"
    assert {"snake_sim.loop", "snake_controller.factory", "snake_study.report"} <= seen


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


def _is_numba_kernel(func: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """Decorated with numba's ``njit`` or ``jit`` (``@njit``, ``@njit(cache=True)``,
    ``@numba.jit(...)``, ``@nb.njit``)."""
    for deco in func.decorator_list:
        target = deco.func if isinstance(deco, ast.Call) else deco
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name in ("njit", "jit"):
            return True
    return False


def _functions(path: Path):
    """(qualified name, lines, numba kernel, comment above the decorators) of every function
    and method in ``path``, nested ones too (``Outer.method.inner``)."""
    text = path.read_text()
    lines = text.splitlines()
    out = []

    def walk(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                first = min([d.lineno for d in child.decorator_list] + [child.lineno])
                above = lines[first - 2].strip() if first >= 2 else ""
                out.append((prefix + child.name, child.end_lineno - child.lineno + 1,
                            _is_numba_kernel(child), above.startswith("#")))
                walk(child, prefix + child.name + ".")
            elif isinstance(child, ast.ClassDef):
                walk(child, prefix + child.name + ".")
            else:
                walk(child, prefix)

    walk(ast.parse(text, filename=str(path)), "")
    return out


def _long_functions() -> dict[str, tuple[int, bool, bool, str]]:
    """``"file.py:qualified name"`` -> (lines, numba kernel, commented, path) of every function
    over MAX_FUNCTION_LINES under src/."""
    found = {}
    for pkg in PACKAGES:
        for path in _sources(pkg):
            for name, n, kernel, commented in _functions(path):
                if n > MAX_FUNCTION_LINES:
                    key = f"{path.name}:{name}"
                    assert key not in found, f"two long functions {key}: name them apart"
                    found[key] = (n, kernel, commented, str(path.relative_to(ROOT)))
    return found


def test_no_function_is_too_long():
    """A function over 100 lines is split, unless it is a compiled (numba) kernel where a split
    costs speed, and then a comment above it says so."""
    long = _long_functions()
    allowed = set(LONG_FUNCTIONS_ALLOWED)
    too_long = [f"{where} {key.partition(':')[2]} ({n} lines)"
                for key, (n, kernel, _, where) in sorted(long.items())
                if not kernel and key not in allowed]
    assert not too_long, f"functions over {MAX_FUNCTION_LINES} lines: {too_long}"
    silent = [f"{where} {key.partition(':')[2]} ({n} lines)"
              for key, (n, kernel, commented, where) in sorted(long.items())
              if kernel and not commented]
    assert not silent, ("numba kernels over the limit with no comment above them saying why "
                        f"they are kept whole: {silent}")
    stale = sorted(allowed - {key for key, (_, kernel, _, _) in long.items() if not kernel})
    assert not stale, (f"no longer over {MAX_FUNCTION_LINES} lines (or gone): remove from "
                       f"LONG_FUNCTIONS_ALLOWED: {stale}")


def test_the_function_length_check_sees_what_it_checks(tmp_path):
    def body(indent: int, n: int = 100) -> str:  # n lines
        return "".join(" " * indent + f"x{i} = {i}\n" for i in range(n))

    module = tmp_path / "m.py"
    module.write_text(
        "import numba\nfrom numba import njit\n\n\n"
        f"def long():\n{body(4)}\n\n"
        f"class C:\n    @staticmethod\n    def short():\n        pass\n\n"
        f"    async def method(self):\n        def inner():\n{body(12)}{body(8, 2)}\n\n"
        f"# kept whole: a kernel\n@njit(cache=True)\ndef kernel():\n{body(4)}\n\n"
        f"@numba.jit(nopython=True)\n@staticmethod\ndef kernel2():\n    pass\n")
    found = {name: (n, kernel, commented) for name, n, kernel, commented in _functions(module)}
    assert found == {
        "long": (101, False, False),
        "C.short": (2, False, False),
        "C.method": (104, False, False),
        "C.method.inner": (101, False, False),
        "kernel": (101, True, True),
        "kernel2": (2, True, False),
    }
    contact = SRC / "snake_sim" / "snake_sim" / "contact.py"
    assert {name for name, _, kernel, _ in _functions(contact) if kernel} >= {
        "coulomb_hold", "solve_box_lcp"}


def test_the_checks_see_what_they_check():
    """The scanners find the imports they look for (so the tests above cannot pass vacuously)."""
    assert set(PACKAGES) >= {"snake_model", "snake_bag", "snake_msgs_py", "snake_node_kit",
                             "snake_sim", "snake_controller", "snake_tools", "snake_study",
                             "snake_bringup"}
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


def test_no_text_file_names_a_machine_path():
    """Docs, configs and scripts give paths relative to the repository (or placeholders), never
    a folder of one machine (the tests and scripts may still create temporary folders)."""
    import re
    import subprocess

    machine = re.compile(r"(^|[^A-Za-z0-9_.$/])/(work|tmp|root|home|Users)/")
    files = subprocess.run(["git", "ls-files", "*.md", "*.yaml", "*.txt", "*.cfg", "*.xml"],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    found = [f"{name}:{i}" for name in files if (ROOT / name).is_file()
             for i, line in enumerate((ROOT / name).read_text().splitlines(), 1)
             if machine.search(line)]
    assert files and not found, found


def _closure(pkg: str) -> dict[str, str]:
    """Every top-level module ``pkg`` reaches through the suite's packages: {module: via}."""
    seen: dict[str, str] = {}
    todo = [(pkg, pkg)]
    while todo:
        current, via = todo.pop()
        for module in _suite_imports(current):
            if module in seen or module == pkg:
                continue
            seen[module] = via if current == pkg else f"{via} -> {current}"
            if module in PACKAGES:
                todo.append((module, seen[module]))
    return seen


@pytest.mark.parametrize("pkg", ["snake_sim", "snake_controller", "snake_msgs_py"])
def test_the_real_time_packages_pull_in_no_bag_or_viewer_library(pkg):
    """The simulator, the controller and the message layer need no bag, MCAP or Foxglove code,
    directly or through another suite package."""
    reached = _closure(pkg)
    banned = {"snake_bag", "snake_tools", "mcap", "mcap_ros2", "rosbags", "foxglove",
              "zstandard", "lz4"}
    assert not {m: reached[m] for m in banned & set(reached)}
    assert "snake_model" in reached and "rclpy" in reached  # the walk reaches what it should


def test_the_bag_library_has_no_ros_import():
    reached = _closure("snake_bag")
    ros = {m for m in reached
           if m in ROS_MODULES or m.endswith("_msgs") or m.startswith("rosidl")}
    suite = {m for m in reached if m in PACKAGES}
    assert not ros and not suite, (sorted(ros), sorted(suite))
    assert "mcap" in reached


def _ros_module(module: str) -> bool:
    top = module.split(".")[0]
    return top in ROS_MODULES or top.endswith("_msgs") or top.startswith("rosidl")


def _ros_reached(starts: list[str]) -> tuple[set[str], dict[str, str]]:
    """The suite modules reached from ``starts`` (imports inside functions too, and the
    packages' ``__init__``), and the ROS imports among them: {module: file:line}."""
    graph = _module_graph()
    modules = {_module_name(p): p for pkg in PACKAGES for p in _sources(pkg)}
    seen, todo, ros = set(), list(starts), {}
    while todo:
        name = todo.pop()
        if name in seen or name not in modules:
            continue
        seen.add(name)
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]  # the packages' __init__
        todo += sorted(graph.get(name, ()))
        for module, _, line in _imports(modules[name]):
            if _ros_module(module):
                ros.setdefault(module, f"{modules[name].relative_to(ROOT)}:{line}")
    return seen, ros


@pytest.mark.parametrize("start", ["snake_study.load_bag", "snake_study.report",
                                   "snake_msgs_py.cdr", "snake_msgs_py.cdr_decode"])
def test_the_bag_report_and_the_codec_import_no_ros(start):
    """``snake-report`` reads a bag without rclpy or message packages: no module it reaches
    (imports inside functions too, and the packages' ``__init__``) imports one. The bytes
    codec is ROS-free too; test_report.py runs the report where ROS cannot be imported."""
    seen, ros = _ros_reached([start])
    assert not ros, f"{start} reaches ROS imports: {ros}"
    assert "snake_msgs_py.fields" in seen  # the walk reaches what it should
    assert start.startswith("snake_msgs_py") or "snake_model" in seen
