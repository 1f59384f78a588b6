#!/usr/bin/env python3
"""
Benchmark: taking the graph's per-step messages as bytes read by asoc_ros/cdr.py.

For each message type the reader covers, one publisher and two subscriptions on the same
topic in one process: one taking rclpy's messages (the baseline), one taking bytes that
:func:`asoc_ros.cdr.decode` reads into a view.  Each round publishes one message and
takes it from both, timing each take (and the read) alone; the message is the size the
graph sends (20 joints, the labelled terrain angles).  Also printed: publishing the same
message typed and as its bytes.  Median and best of 5 batches of 2 000 rounds; every
view is checked field by field against the message it was read from (a reader that
dropped a field would be fast and wrong).  Run: ``./run.sh bench views``.
"""
import os
import statistics
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

ROUNDS, BATCHES = 2000, 5


def messages():
    """Return (type name, message) as the graph sends them."""
    from geometry_msgs.msg import Twist, WrenchStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import Imu, JointState
    from std_msgs.msg import Float64MultiArray, MultiArrayDimension
    joints = JointState(name=[f'asoc_{m}_joint_{j}' for m in range(1, 5) for j in range(5)],
                        position=[0.1] * 20, velocity=[0.2] * 20, effort=[0.3] * 20)
    joints.header.frame_id = 'base_link'
    odom = Odometry(child_frame_id='base_link')
    odom.header.frame_id = 'map'
    terrain = Float64MultiArray(data=[0.01] * 12)
    terrain.layout.dim = [MultiArrayDimension(label='beta', size=4, stride=12),
                          MultiArrayDimension(label='gamma', size=8, stride=8)]
    wrench = WrenchStamped()
    wrench.header.frame_id = 'asoc_1_axle'
    return [('nav_msgs/msg/Odometry', odom), ('sensor_msgs/msg/JointState', joints),
            ('sensor_msgs/msg/Imu', Imu()), ('geometry_msgs/msg/WrenchStamped', wrench),
            ('geometry_msgs/msg/Twist', Twist()), ('std_msgs/msg/Float64MultiArray', terrain)]


def main() -> int:
    import rclpy
    from asoc_ros.cdr import decode, view_equals
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    rclpy.init()
    node = rclpy.create_node('views_bench')
    print(f'take per message, us: median (best) of {BATCHES} batches of {ROUNDS}')
    print(f'{"type":<32} {"rclpy take":>14} {"bytes take":>14} {"read":>12} '
          f'{"bytes + read":>14} {"ratio":>6} | {"publish typed":>14} {"publish bytes":>14}')
    ok = True
    for i, (name, msg) in enumerate(messages()):
        topic = f'views_bench_{i}'
        pub = node.create_publisher(type(msg), topic, 10)
        typed = node.create_subscription(type(msg), topic, lambda m: None, 10)
        raw = node.create_subscription(type(msg), topic, lambda m: None, 10, raw=True)
        data = serialize_message(msg)
        batches = {'typed': [], 'raw': [], 'read': [], 'pub': [], 'pub_raw': []}
        for _ in range(BATCHES):
            t = dict.fromkeys(batches, 0.0)
            for _ in range(ROUNDS):
                a = time.perf_counter()
                pub.publish(msg)
                b = time.perf_counter()
                pub.publish(data)
                t['pub'] += b - a
                t['pub_raw'] += time.perf_counter() - b
                for _ in range(2):  # both published messages, from each subscription
                    a = time.perf_counter()
                    got = typed.handle.take_message(type(msg), False)
                    b = time.perf_counter()
                    taken = raw.handle.take_message(type(msg), True)
                    c = time.perf_counter()
                    view = decode(name, taken[0], Time)
                    d = time.perf_counter()
                    if got is None or taken is None:
                        raise RuntimeError(f'{name}: a take found no message')
                    t['typed'] += b - a
                    t['raw'] += c - b
                    t['read'] += d - c
            for key in batches:
                per = 2 * ROUNDS if key in ('typed', 'raw', 'read') else ROUNDS
                batches[key].append(t[key] / per * 1e6)
        ok &= view_equals(view, got[0])

        def fig(key):
            return f'{statistics.median(batches[key]):6.1f} ({min(batches[key]):5.1f})'
        both = [r + d for r, d in zip(batches['raw'], batches['read'])]
        ratio = statistics.median(both) / statistics.median(batches['typed'])
        print(f'{name:<32} {fig("typed"):>14} {fig("raw"):>14} {fig("read"):>12} '
              f'{statistics.median(both):8.1f} ({min(both):4.1f}) {ratio:5.2f}x | '
              f'{fig("pub"):>14} {fig("pub_raw"):>14}')
    print('every view equal to its message field by field:', 'yes' if ok else 'NO')
    node.destroy_node()
    rclpy.shutdown()
    return 0 if ok else 1


if __name__ == '__main__':
    sys.exit(main())
