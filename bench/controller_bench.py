#!/usr/bin/env python3
"""
Benchmark: the controller's cost and latency.

1. Core update (limits, eq 6, eq 9, saturation) for 4 modules with terrain angles:
   mean and p99 microseconds per call (target <= 20 us, issue 11), beside the bare eq 9
   kinematics call it wraps.
2. Over DDS (loopback): /joint_states -> /wheel_velocity_controller/commands latency of
   the controller node (trigger: joint_states) at 100 Hz and 500 Hz, p50 and p99, beside a
   bare rclpy echo node (JointState in, Float64MultiArray out) measured the same way in
   the same run.  Publisher, nodes and the measuring subscriber live in one process, each
   node on its own executor thread; messages still go through DDS.  The controller runs
   as ``ros2 run`` and bringup run it (without rclpy's QoS-event handlers, on the lean
   executor); the echo is rclpy's defaults, on rclpy's executor.  Target (issue 11): p99
   at 500 Hz <= 1.5x the echo's.
3. The node's callbacks called directly (no DDS, no executor): a joint state and a
   cmd_vel taken, and a stale-stamped joint state refused (it logs a throttled error),
   beside one call of rclpy's own ``throttle_duration_sec`` logging, which the nodes
   no longer use for that reason (``asoc_ros/log_throttle.py``).
Run: ``./run.sh bench controller``.
"""
import os
import sys
import threading
import time

from _timing import call_times
from asoc_ros.control import AsocController
from asoc_ros.kinematics import AsocKinematics
from asoc_ros.robot_description import JointNames, load_robot_description
import numpy as np

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))


ROBOT = load_robot_description()


def core_times(calls: int = 20000):
    rng = np.random.default_rng(0)
    ctrl = AsocController(ROBOT)
    kin = AsocKinematics(ROBOT)
    alpha = rng.uniform(-np.pi, np.pi, 4)
    beta = rng.uniform(-0.3, 0.3, 4)
    gamma = rng.uniform(-0.3, 0.3, (4, 2))
    twist = np.array([0.5, 0.2, 0.1])
    out = {}
    functions = (('controller.update', lambda: ctrl.update(twist, alpha, 0.01, beta, gamma)),
                 ('kinematics.wheel_speeds',
                  lambda: kin.wheel_speeds(twist, alpha, beta, gamma)))
    for name, fn in functions:
        out[name] = call_times(fn, calls)
    return out


def latency(rate_hz: float, use_controller: bool, seconds: float = 4.0):
    from geometry_msgs.msg import Twist
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    context = Context()
    rclpy.init(context=context)
    if use_controller:
        from asoc_ros.nodes.controller import ControllerNode
        node = ControllerNode(context=context, parameter_overrides=[
            Parameter('trigger', value='joint_states'),
            Parameter('joint_state_timeout', value=1.0)])
        from asoc_ros.nodes.main import drop_qos_event_handlers
        drop_qos_event_handlers(node)  # as run_node and bringup run it
    else:
        node = rclpy.create_node('echo', context=context)
        pub = node.create_publisher(Float64MultiArray, '/wheel_velocity_controller/commands', 10)
        node.create_subscription(JointState, '/joint_states',
                                 lambda m: pub.publish(Float64MultiArray(data=[0.0] * 8)), 10)
    driver = rclpy.create_node('driver', context=context)
    js_pub = driver.create_publisher(JointState, '/joint_states', 10)
    cmd_pub = driver.create_publisher(Twist, 'cmd_vel', 10)
    received: list[int] = []
    driver.create_subscription(Float64MultiArray, '/wheel_velocity_controller/commands',
                               lambda m: received.append(time.perf_counter_ns()), 100)
    executors, threads = [], []
    from asoc_ros.nodes.lean_executor import LeanExecutor
    for n in (node, driver):
        # The controller on the executor run_node and bringup give it; the echo and the
        # driver on rclpy's.
        kind = LeanExecutor if use_controller and n is node else SingleThreadedExecutor
        ex = kind(context=context)
        ex.add_node(n)
        threads.append(threading.Thread(target=ex.spin, daemon=True))
        threads[-1].start()
        executors.append(ex)
    msg = JointState()
    msg.name = JointNames(4).joint_states
    msg.position = [0.0] * 16
    msg.velocity = [0.0] * 16
    msg.effort = [0.0] * 16
    twist = Twist()
    twist.linear.x = 0.2
    deadline = time.monotonic() + 10.0
    while (js_pub.get_subscription_count() == 0 or cmd_pub.get_subscription_count() == 0
           or not driver.count_publishers('/wheel_velocity_controller/commands')) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    period = 1.0 / rate_hz
    lat = []
    next_t = time.perf_counter()
    end = next_t + seconds
    while time.perf_counter() < end:
        cmd_pub.publish(twist)
        before = len(received)
        # Stamped like a driver's: the controller runs on these stamps (an unchanged stamp
        # is "no new data", and one far from its clock is refused).
        msg.header.stamp = driver.get_clock().now().to_msg()
        t0 = time.perf_counter_ns()
        js_pub.publish(msg)
        # Pair each joint state with the next command that arrives after it.
        wait_end = time.perf_counter() + period * 0.95
        while len(received) == before and time.perf_counter() < wait_end:
            time.sleep(0.00005)
        if len(received) > before:
            lat.append((received[before] - t0) / 1e3)
        next_t += period
        time.sleep(max(0.0, next_t - time.perf_counter()))
    for ex in executors:
        ex.shutdown(timeout_sec=1.0)
    for thread in threads:
        thread.join(timeout=5.0)
    node.destroy_node()
    driver.destroy_node()
    context.try_shutdown()
    lat = np.array(lat) if lat else np.array([np.nan])
    expected = int(seconds * rate_hz)
    return np.percentile(lat, 50), np.percentile(lat, 99), len(lat) / expected


def callback_times(calls: int = 3000) -> dict:
    """Microseconds per call of the controller node's callbacks, in-process."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState
    from geometry_msgs.msg import Twist
    from asoc_ros.control import Frame
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.main import drop_qos_event_handlers
    context = Context()
    rclpy.init(context=context)
    node = ControllerNode(context=context, parameter_overrides=[
        Parameter('trigger', value='joint_states'), Parameter('joint_state_timeout', value=1.0)])
    drop_qos_event_handlers(node)
    msg = JointState()
    msg.name = JointNames(4).joint_states
    msg.position, msg.velocity, msg.effort = [0.0] * 16, [0.0] * 16, [0.0] * 16
    twist = Twist()
    twist.linear.x = 0.2

    def taken():
        node._on_twist(twist, Frame.BODY)
        msg.header.stamp = node.get_clock().now().to_msg()
        node._on_joints(msg)

    stale = JointState()
    stale.name, stale.position, stale.velocity = msg.name, msg.position, msg.velocity
    logger = node.get_logger()
    functions = (('joint state + cmd_vel taken', taken),
                 ('stale joint state refused', lambda: node._on_joints(stale)),
                 ('rclpy throttled log call', lambda: logger.error(
                     'x', throttle_duration_sec=1e6)))
    out = {}
    try:
        for name, fn in functions:
            for _ in range(100):
                fn()
            t0 = time.perf_counter()
            for _ in range(calls):
                fn()
            out[name] = (time.perf_counter() - t0) / calls * 1e6
    finally:
        node.destroy_node()
        context.try_shutdown()
    return out


def main() -> int:
    core = core_times()
    ok = core['controller.update'][0] <= 20.0
    print('core (4 modules, beta and gamma), microseconds per call:')
    for name, (mean, p99) in core.items():
        print(f'  {name:>24}: mean {mean:6.1f}  p99 {p99:6.1f}')
    print(f'  target: controller.update mean <= 20 us: {"ok" if ok else "MISSED"}')
    print('\ncontroller node callbacks in-process (no DDS), microseconds per call:')
    for name, micros in callback_times().items():
        print(f'  {name:>28}: {micros:7.1f}')
    print('\njoint_states -> wheel command latency over DDS (microseconds):')
    print(f'{"rate":>7} | {"controller p50":>14} | {"p99":>8} | {"answered":>8} | '
          f'{"echo p50":>9} | {"p99":>8} | {"answered":>8} | p99 ratio')
    for rate in (100.0, 500.0):
        c50, c99, cfrac = latency(rate, True)
        e50, e99, efrac = latency(rate, False)
        print(f'{rate:>5.0f}Hz | {c50:>14.0f} | {c99:>8.0f} | {cfrac:>7.0%} | '
              f'{e50:>9.0f} | {e99:>8.0f} | {efrac:>7.0%} | {c99 / e99:8.2f}x')
        if rate == 500.0:
            met = c99 <= 1.5 * e99 and cfrac >= 0.99
            print(f'  target: 500 Hz p99 <= 1.5x the echo, >= 99 % answered: '
                  f'{"ok" if met else "MISSED"}')
        # A latency of commands that never came is no figure: say so, fail the run.
        if cfrac < 0.5 or efrac < 0.5:
            print(f'  MISSED: only {cfrac:.0%} (controller) / {efrac:.0%} (echo) of joint '
                  'states answered: the latency figures above are not measurements')
            ok = False
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
