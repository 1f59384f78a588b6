#!/usr/bin/env python3
"""Benchmark: recording throughput and replay timing.

1. Writer throughput: N serialized JointState messages (the sim's 16-joint message) into
   our BagWriter, beside rosbags' own rosbag2 writer (storage mcap) on the same bytes.
2. Recording over DDS: a local publisher sends JointState at increasing rates for 2 s each
   into the RecorderNode (its own executor thread); the highest rate recorded without
   loss, messages per second (target >= 10 000).
3. Replay timing: a 1 kHz, 2 s bag played at rate 1; lateness of each publish against its
   scheduled time, p50 / p99 (target p99 < 1 ms).
Run: ``./run.sh bench record``.
"""
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
if os.environ.get('VIRTUAL_ENV') and not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = os.environ['VIRTUAL_ENV']

from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from asoc_ros.bag.format import BagWriter, read_messages  # noqa: E402
from asoc_ros.ros_common import wheel_joint_names  # noqa: E402

N = 20000


def sample() -> JointState:
    names = wheel_joint_names(4) + [f'asoc_{n}_alpha' for n in range(1, 5)] + \
        [f'asoc_{n}_beta' for n in range(1, 5)]
    return JointState(name=names, position=[0.1] * 16, velocity=[0.2] * 16, effort=[0.3] * 16)


def writer_throughput(tmp: Path):
    data = serialize_message(sample())
    t0 = time.perf_counter()
    w = BagWriter(tmp / 'ours')
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    for i in range(N):
        w.write('/joint_states', data, 10**18 + i * 10**6, 10**18 + i * 10**6)
    w.close()
    ours = N / (time.perf_counter() - t0)
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    typestore = get_typestore(Stores.ROS2_JAZZY)
    t0 = time.perf_counter()
    with Writer(tmp / 'theirs', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                     typestore=typestore)
        for i in range(N):
            writer.write(conn, 10**18 + i * 10**6, data)
    theirs = N / (time.perf_counter() - t0)
    return ours, theirs


def record_rate(tmp: Path, rate: float, seconds: float = 2.0):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from asoc_ros.bag.record import RecorderNode
    context = Context()
    rclpy.init(context=context)
    bag = tmp / f'rec_{int(rate)}'
    writer = BagWriter(bag)
    recorder = RecorderNode(writer, topics=['/joint_states'], context=context)
    talker = rclpy.create_node('talker', context=context)
    pub = talker.create_publisher(JointState, '/joint_states', 1000)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    deadline = time.monotonic() + 10
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    msg = sample()
    sent = 0
    period = 1.0 / rate
    start = time.perf_counter()
    burst = max(1, int(rate / 200))  # bursts every 5 ms; sleep between (no busy-wait,
    while time.perf_counter() - start < seconds:  # which would take the recorder's core)
        for _ in range(burst):
            pub.publish(msg)
            sent += 1
        target = start + sent * period
        delay = target - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    elapsed = time.perf_counter() - start
    deadline = time.monotonic() + 5
    while writer.topics.get('/joint_states') is not None and \
            writer.topics['/joint_states'].count < sent and time.monotonic() < deadline:
        time.sleep(0.05)
    got = writer.topics['/joint_states'].count if '/joint_states' in writer.topics else 0
    executor.shutdown(timeout_sec=2)
    thread.join(timeout=5)
    recorder.destroy_node()
    talker.destroy_node()
    writer.close()
    context.try_shutdown()
    return sent / elapsed, got, sent


def replay_lateness(tmp: Path):
    import rclpy
    from rclpy.context import Context

    from asoc_ros.bag.replay import PlayerNode, select
    bag = tmp / 'play'
    w = BagWriter(bag)
    w.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
    data = serialize_message(sample())
    for i in range(2000):
        w.write('/joint_states', data, 10**18 + i * 10**6, 10**18 + i * 10**6)
    w.close()
    context = Context()
    rclpy.init(context=context)
    player = PlayerNode(select(list(read_messages(bag))), rate=1.0, context=context)
    player.done.wait(timeout=30)
    late = np.array(player.lateness_ns) / 1e3
    player.destroy_node()
    context.try_shutdown()
    return np.percentile(late, 50), np.percentile(late, 99), len(late)


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix='record_bench_'))
    try:
        ours, theirs = writer_throughput(tmp)
        print(f'writer, {N} JointState (16 joints): ours {ours:,.0f} msg/s, rosbags writer '
              f'{theirs:,.0f} msg/s (ratio {ours / theirs:.2f})')
        best = 0.0
        print('recording over DDS from a local publisher (2 s per rate):')
        for rate in (2000, 5000, 10000, 15000, 20000):
            achieved, got, sent = record_rate(tmp, rate)
            lossless = got == sent
            print(f'  asked {rate:>6} msg/s, sent {achieved:>8,.0f}/s, recorded {got}/{sent}'
                  f'{"" if lossless else "  (loss)"}')
            if lossless:
                best = max(best, achieved)
        print(f'  highest lossless rate: {best:,.0f} msg/s (target >= 10,000: '
              f'{"ok" if best >= 10000 else "MISSED"})')
        p50, p99, n = replay_lateness(tmp)
        print(f'replay at rate 1, 1 kHz bag: lateness p50 {p50:.0f} us, p99 {p99:.0f} us over '
              f'{n} messages (target p99 < 1000 us: {"ok" if p99 < 1000 else "MISSED"})')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
