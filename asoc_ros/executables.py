"""
Every executable of the package, listed once (no rclpy at import).

``setup.py`` installs these as console scripts into ``lib/asoc_ros/`` (where
``ros2 run asoc_ros EXE`` looks), and ``./run.sh run EXE`` runs them from the source tree
through :func:`main` (``python -m asoc_ros.executables EXE [args]``).
"""

from __future__ import annotations

import importlib
import sys
from typing import Optional, Sequence

#: executable name -> ``module:function``.
CONSOLE_SCRIPTS = {
    'isotropy': 'asoc_ros.isotropy_figures:main',
    'urdf': 'asoc_ros.urdf:main',
    'sim': 'asoc_ros.nodes.sim:main',
    'controller': 'asoc_ros.nodes.controller:main',
    'odometry': 'asoc_ros.nodes.odometry:main',
    'terrain_estimator': 'asoc_ros.nodes.terrain_estimator:main',
    'path_follower': 'asoc_ros.nodes.path_follower:main',
    'teleop': 'asoc_ros.nodes.teleop:main',
    'state_publisher': 'asoc_ros.nodes.state_publisher:main',
    'bringup': 'asoc_ros.nodes.bringup:main',
    'experiments': 'asoc_ros.experiments:main',
    'design': 'asoc_ros.design.cli:main',
    'ablation': 'asoc_ros.ablation:main',
    'record': 'asoc_ros.bag.record:main',
    'replay': 'asoc_ros.bag.replay:main',
    'regress': 'asoc_ros.bag.regress:main',
    'render': 'asoc_ros.bag.render:main',
}


def entry_point(name: str):
    """
    Return the function an executable runs.

    :raises KeyError: for an unknown executable.
    """
    module, function = CONSOLE_SCRIPTS[name].split(':')
    return getattr(importlib.import_module(module), function)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m asoc_ros.executables EXE [args]``: runs EXE as its console script would."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] not in CONSOLE_SCRIPTS:
        print(f'unknown executable {args[0]!r}; one of: {", ".join(CONSOLE_SCRIPTS)}'
              if args else f'usage: EXE [args]; one of: {", ".join(CONSOLE_SCRIPTS)}',
              file=sys.stderr)
        return 2
    sys.argv = [args[0], *args[1:]]  # what the console script would have seen
    return entry_point(args[0])() or 0


if __name__ == '__main__':
    sys.exit(main())
