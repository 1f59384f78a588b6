"""
A recorded run's frames: the wheel composed from the bag's /tf against MuJoCo's.

Shared by the recorded-run tests (``test_bringup_e2e``: the default sensors;
``test_frames_e2e``: the paper's).  :func:`compose_wheel` asserts what must hold exactly
in any run (the chain complete, the /tf chain the fused odom pose then the URDF, the
ground-truth frames the sim's odometry) and returns what depends on the estimate.
"""
import math
from typing import NamedTuple

from asoc_ros.bag.format import import_message
from asoc_ros.bag.reader import read_messages
from asoc_ros.tf_buffer import matrix_of, TfBuffer
from asoc_ros.tilt import pose_quaternion
import numpy as np
from rclpy.serialization import deserialize_message


class Frames(NamedTuple):
    """Per sample (every 0.25 s of the run): how far the composed wheel is from MuJoCo's."""

    errors: np.ndarray    # map -> ... -> asoc_1_wheel_1 from MuJoCo's wheel, horizontal, m
    planar: np.ndarray    # the same with the fused pose untilted (the tilt's baseline), m
    tilts: np.ndarray     # the fused base's z axis from MuJoCo's, deg
    heights: np.ndarray   # the fused base's height from MuJoCo's, m
    truth_tilt: float     # MuJoCo's base tilt, mean, deg
    latched: dict         # topic -> its recorded durability

    def summary(self) -> str:
        """Return the line the tests print."""
        e = self.errors
        return (f'estimated vs MuJoCo wheel position (horizontal): mean {e.mean() * 100:.1f} '
                f'cm, p95 {np.percentile(e, 95) * 100:.1f} cm, max {e.max() * 100:.1f} cm '
                f'over {e.size} samples (the fused pose untilted: mean '
                f'{self.planar.mean() * 100:.2f} against {e.mean() * 100:.2f} cm); base tilt '
                f'off by {self.tilts.mean():.2f} deg mean (MuJoCo tilted '
                f'{self.truth_tilt:.2f}), height {self.heights.mean() * 100:.1f} cm')


def _pose_matrix(p):
    return matrix_of((p.position.x, p.position.y, p.position.z),
                     (p.orientation.w, p.orientation.x, p.orientation.y, p.orientation.z))


def compose_wheel(bag) -> Frames:
    """Compose ``map -> odom -> base_link -> asoc_1_wheel_1`` from ``bag`` at every 0.25 s."""
    tf, odom, truth, latched = TfBuffer(), [], [], {}
    for m in read_messages(bag):
        if m.topic == '/terrain_marker':
            latched[m.topic] = m.qos.durability
        if m.topic not in ('/tf', '/tf_static', '/odom', '/ground_truth/odom',
                           '/robot_description'):
            continue
        msg = deserialize_message(m.data, import_message(m.type_name))
        if m.topic in ('/tf', '/tf_static'):
            tf.add_message(msg, static=m.topic == '/tf_static')
        if m.topic in ('/tf_static', '/robot_description'):
            latched[m.topic] = m.qos.durability
        elif m.topic in ('/odom', '/ground_truth/odom'):
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            (odom if m.topic == '/odom' else truth).append((stamp, _pose_matrix(msg.pose.pose)))
    assert latched == {'/tf_static': 'transient_local', '/robot_description': 'transient_local',
                       '/terrain_marker': 'transient_local'}
    assert len(odom) > 1000 and len(truth) > 1000
    start, end = odom[0][0], odom[-1][0]
    true_pose = dict(truth)
    errors, planar, tilts, heights = [], [], [], []
    for stamp, map_base in odom[::25]:  # every 0.25 s of the run
        assert start <= stamp <= end
        wheel = tf.lookup('map', 'asoc_1_wheel_1', stamp)  # raises if any link is missing
        tf.lookup('base_link', 'asoc_4_axle', stamp)  # the axle wrenches' frame is on /tf
        # The plumbing is exact: the /tf chain is the fused odom pose, then the URDF.
        np.testing.assert_allclose(tf.lookup('map', 'base_link', stamp), map_base, atol=1e-9)
        np.testing.assert_allclose(
            tf.lookup('odom', 'base_link', stamp) @ np.linalg.inv(map_base)
            @ tf.lookup('map', 'odom', stamp), np.eye(4), atol=1e-9)
        # MuJoCo's wheel: the sim's true base pose, then the same joints.
        ghost = tf.lookup('map', 'base_link_ground_truth', stamp)
        np.testing.assert_allclose(ghost, true_pose[stamp], atol=1e-9)
        true_wheel = ghost @ tf.lookup('base_link', 'asoc_1_wheel_1', stamp)
        errors.append(float(np.hypot(*(wheel[:2, 3] - true_wheel[:2, 3]))))
        # The same run's baseline: the wheel from the fused pose without its tilt.
        heading = math.atan2(map_base[1, 0], map_base[0, 0])
        level = matrix_of(map_base[:3, 3], pose_quaternion(heading)) @ tf.lookup(
            'base_link', 'asoc_1_wheel_1', stamp)
        planar.append(float(np.hypot(*(level[:2, 3] - true_wheel[:2, 3]))))
        # The base tilts as MuJoCo's does (the IMU's roll and pitch): the angle between
        # the two z axes.
        tilts.append(math.degrees(math.acos(min(1.0, float(map_base[:3, 2] @ ghost[:3, 2])))))
        heights.append(abs(map_base[2, 3] - ghost[2, 3]))
    truth_tilt = float(np.degrees(np.mean([math.acos(min(1.0, m[2, 2])) for _, m in truth])))
    return Frames(np.array(errors), np.array(planar), np.array(tilts), np.array(heights),
                  truth_tilt, latched)
