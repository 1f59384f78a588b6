"""The shape of the code: rclpy in nodes/ and bag/, no import cycles, deps declared (tier 1)."""
import ast
from pathlib import Path
import subprocess
import sys

from conftest import REPO
import pytest

pytestmark = pytest.mark.unit
PACKAGE = REPO / 'asoc_ros'
ROS_SIDE = ('asoc_ros.nodes', 'asoc_ros.bag')


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob('*.py')):
        parts = path.relative_to(REPO).with_suffix('').parts
        name = '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)
        out[name] = path
    return out


def test_the_core_imports_without_rclpy():
    pure = [m for m in modules() if not m.startswith(ROS_SIDE)]
    assert 'asoc_ros.kinematics' in pure and 'asoc_ros.sim.world' in pure
    # rclpy made unimportable: any pure module that reaches for it fails to import.
    code = ('import sys, importlib\nsys.modules["rclpy"] = None\n'
            f'for m in {pure!r}:\n    importlib.import_module(m)\n')
    result = subprocess.run([sys.executable, '-c', code], cwd=REPO, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr


def test_rclpy_is_imported_only_on_the_ros_side():
    for name, path in modules().items():
        if name.startswith(ROS_SIDE):
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ''] if isinstance(node, ast.ImportFrom) else []
            assert not any(n == 'rclpy' or n.startswith('rclpy.') for n in names), name


def imports_of(path: Path, package: str) -> set[str]:
    """asoc_ros modules a file imports, anywhere in it (function-level imports too)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            base = node.module
            found.add(base)
            found.update(f'{base}.{a.name}' for a in node.names)
    return {n for n in found if n.startswith(package)}


def test_no_import_cycles():
    mods = modules()
    graph = {name: {m for m in imports_of(path, 'asoc_ros') if m in mods and m != name
                    and not name.startswith(m + '.') and not (mods[m].name == '__init__.py')}
             for name, path in mods.items()}
    state: dict[str, int] = {}

    def visit(name, trail):
        state[name] = 1
        for dep in sorted(graph[name]):
            if state.get(dep) == 1:
                raise AssertionError('import cycle: ' + ' -> '.join(trail + [name, dep]))
            if state.get(dep) is None:
                visit(dep, trail + [name])
        state[name] = 2
    for name in sorted(graph):
        if state.get(name) is None:
            visit(name, [])


def test_files_stay_small_or_say_why():
    """About 350 lines at most; a longer file states its reason in its docstring."""
    for name, path in modules().items():
        text = path.read_text()
        if len(text.splitlines()) > 360:
            doc = ast.get_docstring(ast.parse(text)) or ''
            assert 'Longer than' in doc, f'{name}: {len(text.splitlines())} lines, no reason'


def test_every_test_file_holds_one_tier():
    for path in sorted((REPO / 'test').glob('test_*.py')):
        tiers = [t for t in ('unit', 'node', 'e2e')
                 if f'pytestmark = pytest.mark.{t}' in path.read_text()]
        assert len(tiers) == 1, (path.name, tiers)


# What a Jazzy user gets for each third-party module the package imports: a rosdep key in
# package.xml (python3-<name> for these), the README's pip line (no key used here), or
# setup.py's extra.
ROSDEP_PYTHON = {'numpy', 'scipy', 'yaml', 'matplotlib', 'tqdm', 'zstandard'}
PIP_ONLY = {'mujoco', 'mcap', 'imageio', 'threadpoolctl'}
EXTRA = {'ray'}


def test_every_imported_package_is_declared_for_a_jazzy_install():
    imported = set()
    for path in modules().values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split('.')[0])
    third_party = imported - set(sys.stdlib_module_names) - {'asoc_ros'}
    package_xml = (REPO / 'package.xml').read_text()
    pip_line = next(line for line in (REPO / 'README.md').read_text().splitlines()
                    if line.startswith('pip install '))
    for name in sorted(third_party):
        if name in ROSDEP_PYTHON:
            assert f'<exec_depend>python3-{name}</exec_depend>' in package_xml, name
        elif name in PIP_ONLY:
            assert f' {name}' in pip_line, name
        elif name in EXTRA:
            assert f"'{name}':" in (REPO / 'setup.py').read_text(), name
        else:  # a ROS package: its own key
            assert f'<exec_depend>{name}</exec_depend>' in package_xml, name
