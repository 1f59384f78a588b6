"""
The version of the code a closed-loop trial runs: a hash of its sources (no rclpy).

A design study's store keys every result with it, so a result is reused only by the
code that made it.  The sources are those the trial module imports, followed through
``asoc_ros`` imports (read with :mod:`ast`, not by importing); MuJoCo's, NumPy's and
SciPy's versions (:func:`physics_versions`) are part of it too, since they change the
numbers.  Each file counts by its
syntax tree without docstrings, so a comment, a docstring or a line break leaves the
version as it is; so does editing a node, a plot or the README.
"""

from __future__ import annotations

import ast
import functools
import hashlib
from pathlib import Path
from typing import Iterable

PACKAGE_DIR = Path(__file__).resolve().parent
#: Where a trial starts: the module whose imports are followed.
TRIAL_MODULE = 'asoc_ros.design.trial'


def _module_file(name: str, root: Path) -> Path | None:
    parts = name.split('.')[1:]
    base = root.joinpath(*parts)
    for candidate in (base.with_suffix('.py'), base / '__init__.py'):
        if candidate.is_file():
            return candidate
    return None


def _imports(path: Path, package: str) -> Iterable[str]:
    tree = ast.parse(path.read_text(encoding='utf-8'))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split('.')[0] == package:
                yield node.module
                for alias in node.names:  # `from asoc_ros.sim import world`
                    yield f'{node.module}.{alias.name}'
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split('.')[0] == package:
                    yield alias.name


def source_files(start: str = TRIAL_MODULE, root: Path = PACKAGE_DIR) -> list[Path]:
    """Return the package's files ``start`` needs, following imports, sorted."""
    package = start.split('.')[0]
    seen: dict[str, Path] = {}
    todo = [start]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = _module_file(name, root)
        if path is None:
            continue  # an attribute (`from asoc_ros.x import y`), not a module
        seen[name] = path
        todo.extend(_imports(path, package))
        # A submodule's package __init__ runs too.
        todo.extend('.'.join(name.split('.')[:i]) for i in range(2, name.count('.') + 1))
    return sorted(set(seen.values()))


def code_of(path: Path) -> str:
    """Return a file's syntax tree without docstrings: what runs, not how it reads."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    scopes = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    for node in ast.walk(tree):
        body = getattr(node, 'body', None)
        if isinstance(node, scopes) and body and isinstance(body[0], ast.Expr) \
                and isinstance(body[0].value, ast.Constant) \
                and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def hash_files(files: Iterable[Path], root: Path, extra: str = '') -> str:
    """Return a short hash of the files' relative names and code (:func:`code_of`)."""
    digest = hashlib.sha256(extra.encode())
    for path in files:
        digest.update(str(path.relative_to(root)).encode() + b'\0')
        digest.update(code_of(path).encode() + b'\0')
    return digest.hexdigest()[:12]


def physics_versions() -> str:
    """
    Return the versions a headless figure depends on, e.g. 'MuJoCo 4.1.0, NumPy 2.4.6'.

    A MuJoCo release moves every figure a little (constraints.txt pins the documented one),
    so the tables print this beside their numbers.
    """
    import mujoco
    import numpy
    import scipy
    return (f'MuJoCo {mujoco.__version__}, NumPy {numpy.__version__}, '
            f'SciPy {scipy.__version__}')


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Return the version of the trial code and of its physics (module docstring)."""
    return hash_files(source_files(), PACKAGE_DIR, physics_versions())
