"""
The path follower node on sim time, stepped by a rig as the sim would (tier 2).

The rig's robot is exactly on the path at every stamp.  Like the sim's graph, the
follower's timer tick sees the odom of the step before it and a ground truth older still,
so any mix-up of a pose's time with the tick's time shows as feedback on an error that
isn't there, or as a tracking error in the score.
"""
import math

from asoc_ros.nodes.messages import stamp_to_msg
from asoc_ros.path import FollowerConfig, PathFollower, square
from conftest import Spinner, wait_for
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

pytestmark = pytest.mark.node

SIDE, SPEED, DT, S0 = 0.75, 1.5, 0.01, 10.0


def odometry(t, x, y, frame='map'):
    msg = Odometry()
    msg.header.stamp = stamp_to_msg(t)
    msg.header.frame_id = frame
    msg.pose.pose.position.x, msg.pose.pose.position.y = float(x), float(y)
    msg.pose.pose.orientation.w = 1.0
    return msg


def near(stamp, t):
    return stamp is not None and abs(stamp - t) < 1e-6  # stamps hold whole nanoseconds


def test_commands_and_score_take_each_pose_at_its_own_stamp(ros_context):
    import rclpy
    from asoc_ros.nodes.path_follower import PathFollowerNode
    node = PathFollowerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('side', value=SIDE),
        Parameter('speed', value=SPEED), Parameter('start_delay', value=0.0),
        Parameter('origin_at_start', value=False), Parameter('planner.acceleration', value=0.0)])
    rig = rclpy.create_node('follower_rig', context=ros_context)
    commands = []
    rig.create_subscription(Twist, 'cmd_vel_inertial', commands.append, 100)
    pub_clock = rig.create_publisher(Clock, '/clock', 10)
    pub_odom = rig.create_publisher(Odometry, 'odom', 10)
    pub_truth = rig.create_publisher(Odometry, '/ground_truth/odom', 10)
    spinner = Spinner(ros_context, node, rig)
    try:
        assert wait_for(lambda: pub_odom.get_subscription_count() and
                        pub_truth.get_subscription_count() and pub_clock.get_subscription_count()
                        and rig.count_publishers('cmd_vel_inertial'))
        path = square(SIDE, SPEED)
        pub_clock.publish(Clock(clock=stamp_to_msg(S0)))
        assert wait_for(lambda: node.get_clock().now().nanoseconds == int(S0 * 1e9))
        steps = int(round((path.duration + 0.5) / DT))
        for k in range(steps):
            s = S0 + k * DT
            x, y = path.sample(k * DT)[0]
            pub_odom.publish(odometry(s, x, y))
            # The ground truth one step older still (before the start: at rest on it).
            tx, ty = path.sample(max(k - 1, 0) * DT)[0]
            pub_truth.publish(odometry(s - DT, tx, ty))
            # Waiting on what the node holds makes the order exact (DDS keeps no order
            # across topics): then the clock moves on and the timer ticks once.
            assert wait_for(lambda: near(node._stamp, s) and near(node._truth_stamp, s - DT))
            before = len(commands)
            pub_clock.publish(Clock(clock=stamp_to_msg(s + DT)))
            assert wait_for(lambda: len(commands) > before), f'no command at step {k}'
        # The first tick starts the path at the stamp of its pose, so each command is the
        # paper follower's at that pose and its stamp: pure feed-forward, no correction.
        follower = PathFollower(path, node.follower_config)
        for k, msg in enumerate(commands[:steps]):
            v, omega = follower.command(k * DT, path.sample(k * DT)[0].tolist() + [0.0])
            # A pose's time mixed up with the tick's, one step apart, is 3 * 1.5 cm/s off.
            assert msg.linear.x == pytest.approx(v[0], abs=1e-6), k
            assert msg.linear.y == pytest.approx(v[1], abs=1e-6), k
            assert msg.angular.z == pytest.approx(omega, abs=1e-9)
        gain = FollowerConfig().position_gain
        assert gain > 0.0  # else the check above could not see a mix-up of times
        # Scored at their own stamps, the odom and the ground truth are on the path.
        # (Against the tick's reference the truth would score 1.5 cm behind at 1.5 m/s.)
        node._finish()
        for scored in ('odom', 'ground_truth'):
            assert node.result[scored]['rms_pct_body'] < 1e-6, (scored, node.result[scored])
        assert math.isfinite(node.result['path_length_m'])
    finally:
        spinner.stop()


def test_with_trigger_odom_every_ground_truth_sample_is_scored_even_after_its_tick(
        ros_context):
    # In lockstep's order at real time (bringup --order chain) the odom of a step ticks the
    # follower before that step's ground truth arrives.  Kept per tick, the first tick
    # had none and the report fell back to scoring the odom (4.53 % against 5.95 %
    # headless, in the e2e test).  Every sample of the path is scored once.
    import rclpy
    from asoc_ros.nodes.path_follower import PathFollowerNode
    node = PathFollowerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('side', value=SIDE),
        Parameter('speed', value=SPEED), Parameter('start_delay', value=0.0),
        Parameter('trigger', value='odom'), Parameter('origin_at_start', value=False),
        Parameter('planner.acceleration', value=0.0)])
    rig = rclpy.create_node('follower_rig', context=ros_context)
    commands = []
    rig.create_subscription(Twist, 'cmd_vel_inertial', commands.append, 100)
    pub_odom = rig.create_publisher(Odometry, 'odom', 10)
    pub_truth = rig.create_publisher(Odometry, '/ground_truth/odom', 10)
    spinner = Spinner(ros_context, node, rig)
    try:
        assert wait_for(lambda: pub_odom.get_subscription_count() and
                        pub_truth.get_subscription_count()
                        and rig.count_publishers('cmd_vel_inertial'))
        path = square(SIDE, SPEED)
        steps = int(round((path.duration + 0.5) / DT))
        for k in range(steps):
            s = S0 + k * DT
            x, y = path.sample(k * DT)[0]
            before = len(commands)
            pub_odom.publish(odometry(s, x, y))
            assert wait_for(lambda: len(commands) > before), f'no command at step {k}'
            pub_truth.publish(odometry(s, x, y))  # after the tick it belongs to
            assert wait_for(lambda: near(node._truth_stamp, s))
        node._finish()
        assert node.result['ground_truth_samples'] == steps
        assert node.result['ground_truth']['rms_pct_body'] < 1e-6
        # The odom's own score is there too, and not what is reported as ground truth.
        assert 'odom' in node.result
    finally:
        spinner.stop()


def test_the_path_starts_only_once_something_takes_its_commands(ros_context):
    # A follower of its own process can see odom before the controller has matched its
    # commands (once 0.94 s before): a path started then runs ahead of a robot that
    # cannot follow it yet.
    import rclpy
    from asoc_ros.nodes.path_follower import PathFollowerNode
    node = PathFollowerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('start_delay', value=0.0),
        Parameter('trigger', value='odom'), Parameter('origin_at_start', value=False),
        Parameter('planner.acceleration', value=0.0)])
    rig = rclpy.create_node('follower_rig', context=ros_context)
    pub_odom = rig.create_publisher(Odometry, 'odom', 10)
    spinner = Spinner(ros_context, node, rig)
    try:
        assert wait_for(lambda: pub_odom.get_subscription_count())
        assert node.pub.get_subscription_count() == 0
        for k in range(5):  # nobody on cmd_vel_inertial: the path holds
            pub_odom.publish(odometry(S0 + k * DT, 0.0, 0.0))
            assert wait_for(lambda: near(node._stamp, S0 + k * DT))
        assert node.follower is None and node._t0 is None
        commands = []
        rig.create_subscription(Twist, 'cmd_vel_inertial', commands.append, 100)
        assert wait_for(lambda: node.pub.get_subscription_count() == 1)
        start = S0 + 5 * DT
        pub_odom.publish(odometry(start, 0.0, 0.0))
        assert wait_for(lambda: commands), 'no command once a subscriber came'
        assert node.follower is not None
        assert near(node._t0, start)  # the path's time counts from the first pose heard
    finally:
        spinner.stop()
