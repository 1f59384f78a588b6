"""
A small tf2 buffer for offline use: recorded /tf and /tf_static composed at any time (no rclpy).

For reading bags (tests, the ``render`` tool) where ``tf2_ros`` is absent.  Like tf2, each
frame has one parent; a lookup walks both frames up to their common ancestor.  Unlike
tf2 it does not interpolate: a dynamic transform is the latest one stamped at or before
the lookup time (static ones hold at every time), which for 100 Hz joint states and
odometry is within one sample.
"""

from __future__ import annotations

import bisect
import dataclasses

from asoc_ros.geometry import quat_to_matrix
import numpy as np


class TransformUnavailable(KeyError):
    """No chain of transforms joins the frames (tf2: LookupException, ExtrapolationException)."""


@dataclasses.dataclass
class _Edge:
    parent: str
    stamps: list[float]
    matrices: list[np.ndarray]


def matrix_of(translation, rotation_wxyz) -> np.ndarray:
    """Return the 4 x 4 homogeneous matrix of a translation and a w-x-y-z quaternion."""
    m = np.eye(4)
    m[:3, :3] = quat_to_matrix(rotation_wxyz)
    m[:3, 3] = translation
    return m


class TfBuffer:
    """Transforms by child frame, in stamp order."""

    def __init__(self) -> None:
        self._edges: dict[str, _Edge] = {}
        self._static: set[str] = set()

    def add(self, parent: str, child: str, stamp: float, matrix: np.ndarray,
            static: bool = False) -> None:
        """
        Store ``parent -> child`` (the child's pose in the parent) at ``stamp``, s.

        :raises ValueError: when ``child`` already has another parent (not a tree).
        """
        edge = self._edges.get(child)
        if edge is None:
            edge = self._edges[child] = _Edge(parent, [], [])
        elif edge.parent != parent:
            raise ValueError(f'frame {child} has two parents: {edge.parent} and {parent}')
        if static:
            self._static.add(child)
            edge.stamps[:], edge.matrices[:] = [float('-inf')], [matrix]
            return
        i = bisect.bisect_right(edge.stamps, stamp)
        edge.stamps.insert(i, stamp)
        edge.matrices.insert(i, matrix)

    def add_message(self, msg, static: bool = False) -> None:
        """Store every transform of a ``tf2_msgs/TFMessage`` (any message of that shape)."""
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            stamp = t.header.stamp.sec + t.header.stamp.nanosec * 1e-9
            self.add(t.header.frame_id, t.child_frame_id, stamp,
                     matrix_of((tr.x, tr.y, tr.z), (q.w, q.x, q.y, q.z)), static)

    def _ancestors(self, frame: str, stamp: float) -> dict[str, np.ndarray]:
        """
        Return ``{ancestor: pose of frame in ancestor}``, ``frame`` first, going up.

        The walk stops below a parent whose transform is younger than ``stamp``.
        """
        out = {frame: np.eye(4)}
        current, pose = frame, np.eye(4)
        while current in self._edges:
            edge = self._edges[current]
            i = bisect.bisect_right(edge.stamps, stamp) - 1
            if i < 0:
                break
            pose = edge.matrices[i] @ pose
            current = edge.parent
            if current in out:
                raise TransformUnavailable(f'a loop through {current}')
            out[current] = pose
        return out

    def lookup(self, target: str, source: str, stamp: float) -> np.ndarray:
        """
        Return the pose of ``source`` in ``target`` at ``stamp`` (tf2's lookupTransform).

        :raises TransformUnavailable: when the frames are not connected at that time.
        """
        from_source = self._ancestors(source, stamp)
        from_target = self._ancestors(target, stamp)
        common = next((f for f in from_target if f in from_source), None)
        if common is None:
            raise TransformUnavailable(
                f'{target} and {source} are not connected at t = {stamp:.3f}')
        return np.linalg.inv(from_target[common]) @ from_source[common]
