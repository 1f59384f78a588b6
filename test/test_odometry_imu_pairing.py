"""Tier 2: the odometry integrates each joint state with the IMU sample of its stamp."""
import math

from asoc_ros.nodes.journal import parse_journal
from conftest import wait_for
import numpy as np
import pytest
from sensor_msgs.msg import Imu
from std_msgs.msg import UInt64MultiArray
from test_estimation_nodes import joint_state, odometry_with_imu

pytestmark = pytest.mark.node

STEPS = 60


def imu_at(stamp, k):
    """Step k's IMU: a yaw rate and a forward acceleration that change every step."""
    msg = Imu()
    msg.header.stamp = stamp
    msg.orientation.w = 1.0
    msg.angular_velocity.z = 0.5 * math.sin(0.7 * k)
    msg.linear_acceleration.x, msg.linear_acceleration.z = 0.5 * math.cos(0.9 * k), 9.81
    return msg


def run(context, order, lag=0, **overrides):
    """
    Feed STEPS steps in ``order`` ('joints first' or 'imu first'), each taken before the next.

    ``lag``: step k's IMU stamped k but holding step k - lag's data (what pairing a joint
    state with the previous step's sample computes).  Returns every odom's (x, y, yaw).
    Each step's input journal entry names that step's joint state and IMU sample, so a
    replay gives the node the same pairs.
    """
    journal = '/odometry/input_journal'
    with odometry_with_imu(context, watch={journal: UInt64MultiArray},
                           publish_input_journal=True, **overrides) as rig:
        poses = []
        for k in range(STEPS):
            joints = joint_state(1.0 + 0.01 * k, np.full(8, 3.0), np.zeros(4))
            imu = imu_at(joints.header.stamp, max(0, k - lag))
            first, second = (rig.joints, rig.imu) if order == 'joints first' else \
                (rig.imu, rig.joints)
            first.publish(joints if first is rig.joints else imu)
            second.publish(imu if second is rig.imu else joints)
            # Each step's odom before the next step: the order within a step is the test's.
            assert wait_for(lambda: rig.rec.count['odom'] > k
                            and rig.rec.count[journal] > k, 5.0), (order, k)
            entry = parse_journal(rig.rec.last[journal])  # DDS numbers its messages from 1
            assert entry.trigger == ('/joint_states', k + 1), entry
            # (The first joint state integrates nothing: it is taken at once.)
            assert k == 0 or ('/imu/data', k + 1) in entry.inputs, entry
            odom = rig.rec.last['odom'].pose.pose
            poses.append((odom.position.x, odom.position.y,
                          2.0 * math.atan2(odom.orientation.z, odom.orientation.w)))
        return np.array(poses)


@pytest.mark.parametrize('overrides', [{}, {'use_accelerometer': True}],
                         ids=['gyro heading', 'Kalman IMU velocity'])
def test_joint_state_before_its_imu_sample_is_integrated_with_it(ros_context, overrides):
    # A real-time sim publishes /joint_states first (the controller's latency), its IMU
    # sample right after: integrated at once with the previous step's sample, the Kalman
    # IMU velocity tracked 14.6 % RMS live against 3.3 % headless (2026-12-24).
    joints_first = run(ros_context, 'joints first', **overrides)
    imu_first = run(ros_context, 'imu first', **overrides)
    assert len(joints_first) == len(imu_first) == STEPS
    np.testing.assert_array_equal(joints_first, imu_first)
    # The negative control: a one-step lag moves the pose, so the equality above shows
    # the pairing, not an IMU the odometry ignores.
    lagged = run(ros_context, 'imu first', lag=1, **overrides)
    assert np.abs(lagged - imu_first).max() > 1e-5
