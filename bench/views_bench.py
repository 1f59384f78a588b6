#!/usr/bin/env python3
"""
Benchmark: taking the graph's per-step messages as bytes read by asoc_ros/cdr.py.

For each message type the reader covers, one publisher and two subscriptions on the same
topic in one process: one taking rclpy's messages (the baseline), one taking bytes that
:func:`asoc_ros.cdr.decode` reads into a view.  Each round publishes one message and
takes it from both, timing each take (and the read) alone; the message is the size the
graph sends (20 joints, the labelled terrain angles).  Also printed: publishing the same
message typed, and writing the view as bytes (asoc_ros/cdr_write.py) and publishing
them.  Median and best of 5 batches of 2 000 rounds; every
view is checked field by field against the message it was read from (a reader that
dropped a field would be fast and wrong).

Then one step of the sim's sensors, as the sim sends them: two sim nodes in the process,
one filling views and publishing their bytes (asoc_ros/cdr_write.py, the default), one
filling and publishing rclpy's messages (``--typed-messages``), a reader on every topic;
the rounds alternate between them, and each reader checks the two nodes' messages equal
field by field.  Run: ``./run.sh bench views``.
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
    from asoc_ros.cdr_write import encode
    from builtin_interfaces.msg import Time
    from rclpy.serialization import serialize_message
    rclpy.init()
    node = rclpy.create_node('views_bench')
    print(f'take per message, us: median (best) of {BATCHES} batches of {ROUNDS}')
    print(f'{"type":<32} {"rclpy take":>14} {"bytes take":>14} {"read":>12} '
          f'{"bytes + read":>14} {"ratio":>6} | {"publish typed":>14} {"write":>12} '
          f'{"publish bytes":>14}')
    ok = True
    for i, (name, msg) in enumerate(messages()):
        topic = f'views_bench_{i}'
        pub = node.create_publisher(type(msg), topic, 10)
        typed = node.create_subscription(type(msg), topic, lambda m: None, 10)
        raw = node.create_subscription(type(msg), topic, lambda m: None, 10, raw=True)
        data = serialize_message(msg)
        batches = {'typed': [], 'raw': [], 'read': [], 'write': [], 'pub': [], 'pub_raw': []}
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
                    encode(name, view)  # what a node publishing the view writes
                    t['write'] += time.perf_counter() - d
                    if got is None or taken is None:
                        raise RuntimeError(f'{name}: a take found no message')
                    t['typed'] += b - a
                    t['raw'] += c - b
                    t['read'] += d - c
            for key in batches:
                per = 2 * ROUNDS if key in ('typed', 'raw', 'read', 'write') else ROUNDS
                batches[key].append(t[key] / per * 1e6)
        ok &= view_equals(view, got[0])

        def fig(key):
            return f'{statistics.median(batches[key]):6.1f} ({min(batches[key]):5.1f})'
        both = [r + d for r, d in zip(batches['raw'], batches['read'])]
        ratio = statistics.median(both) / statistics.median(batches['typed'])
        print(f'{name:<32} {fig("typed"):>14} {fig("raw"):>14} {fig("read"):>12} '
              f'{statistics.median(both):8.1f} ({min(both):4.1f}) {ratio:5.2f}x | '
              f'{fig("pub"):>14} {fig("write"):>12} {fig("pub_raw"):>14}')
    print('every view equal to its message field by field:', 'yes' if ok else 'NO')
    ok &= sim_step(node)
    node.destroy_node()
    rclpy.shutdown()
    return 0 if ok else 1


def sim_step(reader) -> bool:
    """Time one step of the sim's messages, built and published, bytes against typed."""
    from asoc_ros.cdr import view_equals
    from asoc_ros.nodes import views
    from asoc_ros.nodes.sim import SimNode
    from rclpy.parameter import Parameter
    sims = {}
    for label, enabled in (('bytes', True), ('typed', False)):
        views.ENABLED = enabled  # read when the sim makes its publishers
        sims[label] = SimNode(namespace=label,
                              parameter_overrides=[Parameter('lockstep', value=True)])
    views.ENABLED = True
    # One step from each (the sensor noise draws in step with each other from here on).
    outbox = [sim._messages(sim.world) for sim in sims.values()][-1]
    readers = [reader.create_subscription(pub.msg_type, pub.topic_name, lambda m: None, 10)
               for pub, _ in outbox]
    t = {label: {'build': [], 'publish': []} for label in sims}
    for _ in range(BATCHES):
        acc = {(label, k): 0.0 for label in sims for k in ('build', 'publish')}
        for _ in range(ROUNDS // 4):
            for label, sim in sims.items():
                a = time.perf_counter()
                box = last = sim._messages(sim.world)
                b = time.perf_counter()
                sim._publish(box)
                acc[label, 'publish'] += time.perf_counter() - b
                acc[label, 'build'] += b - a
        for (label, key), value in acc.items():
            t[label][key].append(value / (ROUNDS // 4) * 1e6)
    ok = True
    steady = {pub.topic_name for pub, _ in last}  # the first step has a position fix too
    for (pub, _), sub in zip(outbox, readers):  # the last round: bytes first, then typed
        if pub.topic_name not in steady:
            continue
        taken = []
        while (got := sub.handle.take_message(pub.msg_type, False)) is not None:
            taken.append(got[0])
        ok &= len(taken) >= 2 and view_equals(taken[-2], taken[-1])
    print(f"\none step of the sim's messages ({len(last)} messages), us: median (best) "
          f'of {BATCHES} batches of {ROUNDS // 4}')
    print(f'{"sim publishes":<16} {"build":>14} {"publish":>14} {"step":>14}')
    for label in sims:
        step = [b + p for b, p in zip(t[label]['build'], t[label]['publish'])]
        print(f'{label:<16} ' + ' '.join(
            f'{statistics.median(v):6.1f} ({min(v):5.1f})'
            for v in (t[label]['build'], t[label]['publish'], step)))
    ratio = statistics.median([b + p for b, p in zip(t['bytes']['build'],
                                                     t['bytes']['publish'])]) / \
        statistics.median([b + p for b, p in zip(t['typed']['build'], t['typed']['publish'])])
    print(f"bytes / typed: {ratio:.2f}x; both sims' messages equal field by field:",
          'yes' if ok else 'NO')
    for sim in sims.values():
        sim.destroy_node()
    return ok


if __name__ == '__main__':
    sys.exit(main())
