"""
The sim node on a private Context (tier 2) and as the installed `sim` (tier 3).

In-process first, then the installed executable in its own process.
"""
import time

from asoc_ros.nodes.messages import inclination_from_msg
from conftest import Spinner, TopicWatcher, wait_for
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.node


class Probe(TopicWatcher):
    """A node that records the latest message (and a count) of every sim topic."""

    TOPICS = {'/joint_states': JointState, '/asoc_1/axle_wrench': WrenchStamped,
              '/asoc_4/axle_wrench': WrenchStamped, '/imu/data': Imu,
              '/ground_truth/odom': Odometry, '/position_fix': PoseWithCovarianceStamped,
              '/ground_truth/terrain_inclination': Float64MultiArray, '/clock': Clock,
              '/tf': TFMessage}

    def __init__(self, context):
        super().__init__(context, self.TOPICS, name='probe')
        self.commands = self.node.create_publisher(
            Float64MultiArray, '/wheel_velocity_controller/commands', 10)

    def clock(self):
        msg = self.last.get('/clock')
        return None if msg is None else msg.clock.sec + msg.clock.nanosec * 1e-9

    def send(self, values):
        self.commands.publish(Float64MultiArray(data=[float(v) for v in values]))


@pytest.fixture
def sim(ros_context):
    from asoc_ros.nodes.sim import SimNode
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('fix_rate', value=2.0),
        Parameter('terrain.sigma', value=0.015)])
    probe = Probe(ros_context)
    spinner = Spinner(ros_context, node, probe.node)
    yield node, probe
    spinner.stop()


def test_viewer_without_a_display_says_so_and_runs_headless(ros_context, monkeypatch):
    from asoc_ros.nodes.sim import SimNode
    monkeypatch.delenv('DISPLAY', raising=False)
    monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('viewer', value=True), Parameter('real_time_factor', value=0.0)])
    try:
        assert node._viewer is None
        assert wait_for(lambda: node.world.time > 0.1, 10.0)  # the physics runs on
    finally:
        node.destroy_node()


def test_terrain_marker_is_latched_and_draws_the_ground_the_wheels_touch(sim):
    from asoc_ros.nodes.messages import LATCHED
    from visualization_msgs.msg import Marker
    node, probe = sim
    got = []
    probe.node.create_subscription(Marker, '/terrain_marker', got.append, LATCHED)  # late
    assert wait_for(lambda: got, 10.0)
    marker = got[-1]
    assert (marker.type, marker.header.frame_id) == (Marker.TRIANGLE_LIST, 'map')
    terrain = node.world.terrain
    rows, cols = terrain.heights.shape
    assert len(marker.points) == 3 * 2 * (rows - 1) * (cols - 1)
    points = np.array([[p.x, p.y, p.z] for p in marker.points])
    np.testing.assert_allclose(terrain.height(points[:, 0], points[:, 1]), points[:, 2],
                               atol=1e-12)
    assert np.ptp(points[:, 2]) > 0.03  # sigma 1.5 cm terrain, not a flat sheet


def test_publishes_every_topic_a_real_robot_would(sim):
    node, probe = sim
    assert wait_for(lambda: all(probe.count[t] > 2 for t in probe.TOPICS), 20.0), probe.count
    js = probe.last['/joint_states']
    assert js.name[:2] == ['asoc_1_wheel_1', 'asoc_1_wheel_2']
    assert 'asoc_4_alpha' in js.name and 'asoc_4_beta' in js.name
    assert 'asoc_4_suspension' in js.name  # the URDF's prismatic joints: /tf places them
    assert len(js.position) == len(js.velocity) == len(js.effort) == len(js.name) == 20
    wrench = probe.last['/asoc_1/axle_wrench']
    assert wrench.header.frame_id == 'asoc_1_axle'
    assert 20.0 < wrench.wrench.force.z < 120.0  # carries a share of 22 kg
    odom = probe.last['/ground_truth/odom']
    assert (odom.header.frame_id, odom.child_frame_id) == ('map', 'base_link_ground_truth')
    # Its own frame on /tf (composed while someone subscribes, as here), never base_link.
    (truth,) = probe.last['/tf'].transforms
    assert (truth.header.frame_id, truth.child_frame_id) == ('map', 'base_link_ground_truth')
    beta, gamma = inclination_from_msg(probe.last['/ground_truth/terrain_inclination'], 4)
    assert beta.shape == (4,) and gamma.shape == (4, 2)
    imu = probe.last['/imu/data']
    assert imu.linear_acceleration.z == pytest.approx(9.81, abs=1.0)
    assert probe.last['/position_fix'].header.frame_id == 'map'
    # Stamps are physics time, the time /clock publishes.
    stamp = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
    assert stamp > 0 and probe.clock() >= stamp - 0.05


def test_commands_drive_the_robot_and_time_out_to_a_brake(sim):
    node, probe = sim
    # Both topics it reads: /clock may arrive before the first ground truth (a CI run).
    assert wait_for(lambda: probe.clock() is not None and '/ground_truth/odom' in probe.last,
                    10.0)

    def x():
        return probe.last['/ground_truth/odom'].pose.pose.position.x

    x0 = x()
    t_end = probe.clock() + 2.0
    while probe.clock() < t_end:  # keep commanding (faster than command_timeout)
        last_send = time.monotonic()  # the sim takes it at or after this instant
        probe.send([5.0] * 8)
        wait_for(lambda: False, 0.02)
    assert x() - x0 > 0.3
    np.testing.assert_allclose(node.world.setpoints, 5.0)
    # Stop commanding: once the command is command_timeout (0.5 s) old in sim time *and*
    # in wall time, every wheel is braked.  This sim free-runs (many times real time), so
    # sim time alone would brake within a few wall milliseconds, under a healthy
    # controller's feet.
    t_stop = probe.clock()
    assert wait_for(lambda: np.all(node.world.setpoints == 0.0), 10.0)
    assert time.monotonic() - last_send >= 0.5
    assert probe.clock() - t_stop >= 0.5


def test_the_states_before_the_first_command_are_said_apart(sim):
    node, probe = sim
    assert node.answer_summary() is None or 'no wheel command came' in node.answer_summary()
    assert wait_for(lambda: node.joint_states_sent > 20, 10.0)
    assert 'no wheel command came for any of' in node.answer_summary()
    probe.send([1.0] * 8)
    assert wait_for(lambda: node.commands_received == 1, 10.0)
    before = node.states_before_command
    assert before >= 20
    # Only the newest state before it is the first command's to answer.
    assert sum(node.answer_latency.counts) == 1
    assert wait_for(lambda: node.joint_states_sent > before + 10, 10.0)
    low = node.joint_states_sent - before  # the sim runs on while the summary is read
    summary = node.answer_summary()
    high = node.joint_states_sent - before
    assert f'{before} sent before the first command' in summary, summary
    assert low <= int(summary.split(' % of ')[1].split()[0]) <= high, (low, summary, high)


def test_bad_commands_are_rejected_while_publishing_continues(sim):
    node, probe = sim
    # A long timeout (a runtime parameter), so the good command is still held at the end
    # whatever the machine's speed: the only thing that could change it is a bad command.
    assert node.set_parameters([Parameter('command_timeout', value=60.0)])[0].successful
    assert node.params.command_timeout == 60.0
    assert wait_for(lambda: probe.count['/joint_states'] > 0, 10.0)
    probe.send([2.0] * 8)
    assert wait_for(lambda: np.all(node.world.setpoints == 2.0), 10.0)
    before = probe.count['/joint_states']
    answers = sum(node.answer_latency.counts)
    for bad in ([1.0] * 7, [float('nan')] + [1.0] * 7, [float('inf')] * 8, []):
        probe.send(bad)
    assert wait_for(lambda: node.commands_rejected >= 4, 10.0)
    assert sum(node.answer_latency.counts) == answers  # a rejected command answers nothing
    assert wait_for(lambda: probe.count['/joint_states'] > before + 20, 10.0)
    np.testing.assert_array_equal(node.world.setpoints, 2.0)  # the last good one, held


def test_a_step_whose_messages_fail_sends_nothing_stale_and_the_sim_goes_on(sim):
    node, probe = sim
    assert wait_for(lambda: probe.count['/joint_states'] > 2, 10.0)
    real = node._messages
    failing = {'calls': 0}

    def broken(world):
        failing['calls'] += 1
        raise RuntimeError('a sensor model fault')
    node._messages = broken
    try:
        assert wait_for(lambda: failing['calls'] > 20, 10.0)
        wait_for(lambda: False, 0.3)  # a message already in flight arrives
        count, stamp = probe.count['/joint_states'], probe.last['/joint_states'].header.stamp
        calls = failing['calls']
        wait_for(lambda: False, 0.5)  # hundreds of failed steps (free-running)
        assert failing['calls'] > calls + 20
        # Not one joint state meanwhile: the last good step was not said again as new.
        assert probe.count['/joint_states'] == count
        assert probe.last['/joint_states'].header.stamp == stamp
    finally:
        node._messages = real
    assert wait_for(lambda: probe.count['/joint_states'] > count + 10, 10.0)


def test_reset_and_pause_services(sim):
    node, probe = sim
    client_node = probe.node
    reset = client_node.create_client(Trigger, '/sim/reset')
    pause = client_node.create_client(SetBool, '/sim/pause')
    assert reset.wait_for_service(timeout_sec=10.0) and pause.wait_for_service(timeout_sec=10.0)
    assert wait_for(lambda: (probe.clock() or 0.0) > 1.0, 20.0)
    result = pause.call(SetBool.Request(data=True), timeout_sec=10.0)
    assert result.success
    paused_at = node.world.time
    wait_for(lambda: False, 0.3)
    assert node.world.time == paused_at
    # Once the queued messages are through, /clock stands still too.
    wait_for(lambda: False, 0.5)
    seen = probe.clock()
    wait_for(lambda: False, 0.3)
    assert probe.clock() == seen <= paused_at
    assert pause.call(SetBool.Request(data=False), timeout_sec=10.0).success
    assert wait_for(lambda: probe.clock() > paused_at + 0.5, 10.0)
    result = reset.call(Trigger.Request(), timeout_sec=20.0)
    assert result.success, result.message
    assert wait_for(lambda: probe.clock() < paused_at, 10.0)


def test_invalid_parameters_refuse_to_start(ros_context):
    from asoc_ros.nodes.sim import SimNode
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException):
        SimNode(context=ros_context, parameter_overrides=[Parameter('friction', value=-1.0)])
    with pytest.raises(ValueError, match='wheel_joints'):
        SimNode(context=ros_context, parameter_overrides=[
            Parameter('wheel_joints', value=['a', 'b'])])
    with pytest.raises(ValueError, match='whole multiple'):
        SimNode(context=ros_context, parameter_overrides=[
            Parameter('timestep', value=0.003)])


def test_commands_beyond_the_drive_limit_are_clamped_like_a_motor_driver(sim):
    node, probe = sim
    assert node.set_parameters([Parameter('command_timeout', value=60.0)])[0].successful
    assert wait_for(lambda: probe.count['/joint_states'] > 0, 10.0)
    probe.send([1e9, -1e9] * 4)
    limit = node.robot.max_wheel_speed
    assert wait_for(lambda: np.all(np.abs(node.world.setpoints) == limit), 10.0)
    np.testing.assert_array_equal(node.world.setpoints, [limit, -limit] * 4)


def test_leaving_the_terrain_brakes_pauses_and_reset_recovers(ros_context):
    from asoc_ros.nodes.sim import SimNode

    # Started beyond the field's edge (x -2.79 .. 7.29 m): off the terrain at once.
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('start_x', value=8.0)])
    probe = Probe(ros_context)
    spinner = Spinner(ros_context, node, probe.node)
    try:
        assert wait_for(lambda: node._off_terrain is not None, 10.0)
        assert 'left the terrain' in node._off_terrain and node._paused
        probe.send([5.0] * 8)  # refused while stopped
        t = node.world.time
        assert not wait_for(lambda: node.world.time > t, 0.3)  # paused: time stands still
        np.testing.assert_array_equal(node.world.setpoints, 0.0)
        resume = probe.node.create_client(SetBool, '/sim/pause')
        assert resume.wait_for_service(timeout_sec=10.0)
        assert not resume.call(SetBool.Request(data=False), timeout_sec=10.0).success
        assert node.set_parameters([Parameter('start_x', value=0.0)])[0].successful
        reset = probe.node.create_client(Trigger, '/sim/reset')
        assert reset.wait_for_service(timeout_sec=10.0)
        assert reset.call(Trigger.Request(), timeout_sec=10.0).success
        assert wait_for(lambda: node.world.time > 0.5, 10.0)  # running again
        assert node._off_terrain is None
    finally:
        spinner.stop()


def test_the_world_knows_when_the_robot_is_off_the_field():
    from asoc_ros.sim.world import World
    world = World()
    world.reset()
    assert world.off_terrain() is None
    q = world._free_qpos
    world.data.qpos[q] = 8.0  # the field spans -2.79 .. 7.29 m (centred on the square)
    assert 'left the terrain' in world.off_terrain()
    world.data.qpos[q] = 1.0
    world.data.qpos[q + 2] = -3.0
    assert 'fell through' in world.off_terrain()


def test_a_free_running_sim_never_brakes_under_a_healthy_controller(ros_context):
    """
    Free-running, the sim's command timeout needs wall time too.

    Sim time outruns the controller many times over on a fast machine; a command timeout
    measured in sim time alone fired dozens of times while commands kept coming.  How far
    sim time outruns wall time depends on the machine (4x idle, 2x loaded, under 1x on a
    slow CI host), so the rule itself is unit-tested with both clocks given
    (test_sim_watchdog.py); here the whole graph runs under it.
    """
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.sim import SimNode
    from geometry_msgs.msg import Twist
    sim = SimNode(context=ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0)])
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('trigger', value='joint_states'),
        Parameter('cmd_vel_timeout', value=60.0)])  # the teleop side is not under test
    probe = Probe(ros_context)
    cmd = probe.node.create_publisher(Twist, 'cmd_vel', 10)
    spinner = Spinner(ros_context, sim, controller, probe.node)
    try:
        assert wait_for(lambda: cmd.get_subscription_count() > 0, 10.0)
        twist = Twist()
        twist.linear.x = 0.3
        # Until 4 s of sim time (8 command timeouts), however fast this machine runs it.
        wall_start, sim_start = time.monotonic(), sim.world.time
        received = sim.commands_received
        while sim.world.time < sim_start + 4.0 and time.monotonic() < wall_start + 60.0:
            cmd.publish(twist)
            wait_for(lambda: False, 0.05)
        speed = (sim.world.time - sim_start) / (time.monotonic() - wall_start)
        assert sim.world.time >= sim_start + 4.0, 'the sim did not reach 4 s in 60 s'
        assert sim.commands_received - received > 40  # answering, far faster than the timeout
        # Each answer timed from its joint state (what bringup and bench/realtime_load.py
        # report): a controller in the same executor takes milliseconds, not seconds.
        assert sum(sim.answer_latency.counts) > 40
        p50, p99 = sim.answer_latency.percentiles((50, 99))
        assert 0.0 < p50 <= p99 < 1000.0, (p50, p99)
        # Said at the sim's teardown, as bringup says it (a launch-file graph has no
        # bringup to count for it).
        summary = sim.answer_summary()
        sent = int(summary.split(' % of ')[1].split()[0])
        assert sent <= sim.joint_states_sent - sim.states_before_command, summary
        assert f'{p50} ms after' in summary and f'{p99} ms (99th' in summary, summary
        assert sim.command_timeouts == 0, f'braked at {speed:.2f}x real time'
        assert np.all(np.abs(sim.world.setpoints) > 0.1)  # and the wheels are driven
    finally:
        spinner.stop()


def test_runtime_parameters_of_the_sim_change_what_it_does(sim):
    node, probe = sim
    assert wait_for(lambda: probe.count['/position_fix'] > 2, 20.0)
    # fix_rate 0: position fixes stop.
    assert node.set_parameters([Parameter('fix_rate', value=0.0)])[0].successful
    wait_for(lambda: False, 0.2)  # let a fix already in flight arrive
    fixes, t = probe.count['/position_fix'], probe.clock()
    assert wait_for(lambda: probe.clock() > t + 3.0, 20.0)  # 3 s of sim time, 2 Hz before
    assert probe.count['/position_fix'] == fixes
    # noise off: exact sensors, and the IMU says so in its covariance.
    assert probe.last['/imu/data'].orientation_covariance[0] > 1e-10
    assert node.set_parameters([Parameter('noise', value=False)])[0].successful
    t = probe.clock()
    assert wait_for(lambda: probe.clock() > t + 0.5, 20.0)
    assert probe.last['/imu/data'].orientation_covariance[0] == pytest.approx(1e-12)
    # real_time_factor 0.5: sim time now runs at half wall speed (it free-ran before).  Half,
    # not 1: a slow CI host runs this sim at little more than real time, and pacing is what
    # is under test, not the host's speed.
    assert node.set_parameters([Parameter('real_time_factor', value=0.5)])[0].successful
    wait_for(lambda: False, 0.2)
    t, wall = probe.clock(), time.monotonic()
    assert wait_for(lambda: probe.clock() > t + 1.0, 10.0)
    assert 0.35 < (probe.clock() - t) / (time.monotonic() - wall) < 0.65


def test_a_lockstep_sim_steps_on_each_command_and_brakes_without_one(ros_context):
    from asoc_ros.nodes.sim import SimNode
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('lockstep', value=True), Parameter('lockstep_timeout', value=0.2)])
    probe = Probe(ros_context)
    spinner = Spinner(ros_context, node, probe.node)
    try:
        commands = next(s for s in node.subscriptions
                        if s.topic_name == '/wheel_velocity_controller/commands')
        # Matched on both sides: a command sent before the sim's side matched is lost.
        assert wait_for(lambda: probe.commands.get_subscription_count() > 0
                        and commands.get_publisher_count() > 0
                        and probe.count['/joint_states'] > 0, 10.0)
        assert probe.clock() == 0.0  # it waits for the first command (repeating step 0)
        drive = np.full(8, 2.0)
        for k in range(1, 6):  # each command, exactly one step
            before = probe.clock()
            probe.send(drive)
            assert wait_for(lambda: probe.clock() != before, 5.0), k
            assert node._steps == k
        assert wait_for(lambda: node.lockstep.timeouts >= 2, 5.0)  # no answer: brake, go on
        assert node.command_timeouts >= 2 and not np.any(node._command)
        t = probe.clock()
        assert wait_for(lambda: probe.clock() > t, 5.0)
        assert node.commands_rejected == 0
    finally:
        spinner.stop()
