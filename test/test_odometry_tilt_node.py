"""The odometry node's poses in 3D: the IMU's roll and pitch, the start's height (tier 2)."""
import math

from asoc_ros.geometry import axis_angle_quaternion
from asoc_ros.tf_buffer import matrix_of
from asoc_ros.tilt import roll_pitch
from conftest import wait_for
from geometry_msgs.msg import PoseWithCovarianceStamped
import numpy as np
import pytest
from sensor_msgs.msg import Imu
from test_estimation_nodes import feed, joint_state, odometry_with_imu
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.node


def test_odometry_node_tilts_its_poses_with_the_imu_and_keeps_map_odom_planar(ros_context):
    """REP-105 in 3D: /odom and odom -> base_link carry the IMU's roll and pitch."""
    with odometry_with_imu(ros_context, {'/tf': TFMessage}, initial_z=0.3) as rig:
        tf = rig.rec
        q = axis_angle_quaternion((1.0, 0.5, 0.0), math.radians(6.0))
        imu = Imu()
        imu.orientation.w, imu.orientation.x, imu.orientation.y, imu.orientation.z = q
        imu.orientation_covariance = [4e-6, 0.0, 0.0, 0.0, 4e-6, 0.0, 0.0, 0.0, 4e-6]
        imu.linear_acceleration.z = 9.81
        fix = rig.rec.node.create_publisher(PoseWithCovarianceStamped, '/position_fix', 10)
        assert wait_for(lambda: fix.get_subscription_count() > 0, 10.0)
        feed(rig, imu, 20)
        msg = PoseWithCovarianceStamped()  # 5 cm off: map -> odom moves
        msg.pose.pose.position.x, msg.pose.pose.orientation.w = 0.05, 1.0
        msg.pose.covariance = np.diag([1e-4, 1e-4, 1.0, 1.0, 1.0, 1e-4]).ravel().tolist()
        fix.publish(msg)
        wait_for(lambda: False, 0.2)
        feed(rig, imu, 20, t0=1.2)
        assert wait_for(lambda: rig.rec.last['odom'].header.stamp.nanosec >= 390_000_000
                        and tf.last.get('/tf') is not None and
                        tf.last['/tf'].transforms[0].header.stamp
                        == rig.rec.last['odom'].header.stamp, 10.0)
        pose = rig.rec.last['odom'].pose
        o = pose.pose.orientation
        assert roll_pitch((o.w, o.x, o.y, o.z)) == pytest.approx(roll_pitch(q), abs=1e-9)
        assert pose.pose.position.z == 0.3  # the start's height: no fix carries one
        assert pose.pose.position.x > 0.01  # the fix moved the fused pose
        cov = np.array(pose.covariance).reshape(6, 6)
        assert (cov[3, 3], cov[4, 4], cov[2, 2]) == (4e-6, 4e-6, 1e3)  # z not estimated
        matrices = []
        for t in tf.last['/tf'].transforms:
            r, p = t.transform.rotation, t.transform.translation
            matrices.append(matrix_of((p.x, p.y, p.z), (r.w, r.x, r.y, r.z)))
        map_odom, odom_base = matrices
        p, r = pose.pose.position, pose.pose.orientation
        np.testing.assert_allclose(map_odom @ odom_base, matrix_of((p.x, p.y, p.z),
                                                                   (r.w, r.x, r.y, r.z)),
                                   atol=1e-9)
        assert abs(map_odom[2, 3]) < 1e-12 and abs(map_odom[2, 2] - 1.0) < 1e-12  # planar
        assert odom_base[2, 3] == 0.3
        for k in range(40, 60):  # the IMU falls silent: tilt held, its variance unknown
            rig.joints.publish(joint_state(1.0 + 0.01 * k, np.zeros(8), np.zeros(4)))
            wait_for(lambda: False, 0.002)
        assert wait_for(lambda: rig.rec.last['odom'].pose.covariance[21] == 1e3, 10.0)
