#!/usr/bin/env python3
"""
Benchmark: recording throughput and replay timing.

1. Writer throughput: N serialized JointState messages (the sim's 16-joint message) into
   our BagWriter, beside rosbags' own rosbag2 writer (storage mcap) on the same bytes.
2. Recording over DDS: a publisher process sends JointState at increasing rates for 2 s
   each into the RecorderNode (run as `record` runs it: executor for discovery, backlogs
   drained straight from the subscriptions); the highest rate recorded without loss,
   messages per second (target >= 10 000).  Baseline in the same run: the same node
   driven by the executor alone, one callback per message (what the recorder did before).
3. Replay timing: a 1 kHz, 2 s bag played at rate 1; lateness of each publish against its
   scheduled time, p50 / p99 (target p99 < 1 ms).
Run: ``./run.sh bench record``.
"""
import os
from pathlib import Path
import shutil
import sys
import tempfile
import threading
import time

from asoc_ros.bag.format import BagWriter
from asoc_ros.bag.reader import read_messages
from asoc_ros.robot_description import JointNames
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
if os.environ.get('VIRTUAL_ENV') and not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = os.environ['VIRTUAL_ENV']


N = 20000


def sample() -> JointState:
    names = JointNames(4).joint_states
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
    from rosbags.typesys import get_typestore, Stores
    typestore = get_typestore(Stores.ROS2_JAZZY)
    t0 = time.perf_counter()
    with Writer(tmp / 'theirs', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/joint_states', 'sensor_msgs/msg/JointState',
                                     typestore=typestore)
        for i in range(N):
            writer.write(conn, 10**18 + i * 10**6, data)
    theirs = N / (time.perf_counter() - t0)
    return ours, theirs


TALKER = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('talker')
pub = node.create_publisher(JointState, '/joint_states',
                            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
deadline = time.monotonic() + 15
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(0.5)
names = [f'j{i}' for i in range(16)]
msg = JointState(name=names, position=[0.1] * 16, velocity=[0.2] * 16, effort=[0.3] * 16)
sent, period, burst = 0, 1.0 / rate, max(1, int(rate / 200))
start = time.perf_counter()
while time.perf_counter() - start < seconds:  # bursts every 5 ms, sleeping between
    for _ in range(burst):
        pub.publish(msg)
        sent += 1
    delay = start + sent * period - time.perf_counter()
    if delay > 0:
        time.sleep(delay)
elapsed = time.perf_counter() - start
time.sleep(1.0)  # let reliable delivery finish before the writer goes away
print(sent, sent / elapsed)
"""


def record_rate(tmp: Path, rate: float, seconds: float = 2.0, drain: bool = True):
    """
    Record what a talker process publishes as JointState at ``rate``.

    The recorder (this process, its own loop as `record` runs it) writes what arrives.
    Returns (rate sent, got, sent).
    """
    import subprocess

    from asoc_ros.bag.record import RecorderNode
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    context = Context()
    rclpy.init(context=context)
    writer = BagWriter(tmp / f'rec_{int(rate)}_{int(drain)}')
    recorder = RecorderNode(writer, topics=['/joint_states'], context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(recorder)
    stop = threading.Event()
    if drain:
        thread = threading.Thread(target=recorder.spin, args=(executor, stop.is_set),
                                  daemon=True)
    else:
        def callbacks_only():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.01)
        thread = threading.Thread(target=callbacks_only, daemon=True)
    thread.start()
    talker = subprocess.run([sys.executable, '-c', TALKER, str(rate), str(seconds)],
                            capture_output=True, text=True, timeout=60)
    sent, achieved = talker.stdout.split()
    sent = int(sent)
    deadline = time.monotonic() + 5
    count = lambda: writer.topics['/joint_states'].count if '/joint_states' in writer.topics \
        else 0  # noqa: E731
    while count() < sent and time.monotonic() < deadline:
        time.sleep(0.05)
    got = count()
    stop.set()
    thread.join(timeout=5)
    recorder.destroy_node()
    writer.close()
    context.try_shutdown()
    return float(achieved), got, sent


def replay_lateness(tmp: Path):
    from asoc_ros.bag.player import PlayerNode, select
    import rclpy
    from rclpy.context import Context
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


def pacing_baseline(n: int = 2000, period: float = 0.001):
    """
    Time the player's wait (sleep, then spin the last 2 ms) with nothing published.

    It says how late this machine wakes a Python thread at all.
    """
    from asoc_ros.bag.player import wait_until
    late = []
    start = time.perf_counter()
    for i in range(n):
        target = start + i * period
        wait_until(target)
        late.append(time.perf_counter() - target)
    late = np.array(late) * 1e6
    return np.percentile(late, 50), np.percentile(late, 99)


def main() -> int:
    tmp = Path(tempfile.mkdtemp(prefix='record_bench_'))
    try:
        ours, theirs = writer_throughput(tmp)
        print(f'writer, {N} JointState (16 joints): ours {ours:,.0f} msg/s, rosbags writer '
              f'{theirs:,.0f} msg/s (ratio {ours / theirs:.2f})')
        best = {True: 0.0, False: 0.0}
        print('recording over DDS from a publisher process (2 s per rate):')
        for rate in (2000, 5000, 10000, 20000, 30000, 40000):
            for drain in (True, False):
                achieved, got, sent = record_rate(tmp, rate, drain=drain)
                lossless = got == sent
                print(f'  {"drained " if drain else "callback"}: asked {rate:>6} msg/s, sent '
                      f'{achieved:>8,.0f}/s, recorded {got}/{sent}'
                      f'{"" if lossless else "  (loss)"}')
                if lossless:
                    best[drain] = max(best[drain], achieved)
        print(f'  highest lossless rate: {best[True]:,.0f} msg/s, executor callbacks alone '
              f'{best[False]:,.0f} msg/s (ratio {best[True] / max(best[False], 1):.1f}; '
              f'target >= 10,000: {"ok" if best[True] >= 10000 else "MISSED"})')
        p50, p99, n = replay_lateness(tmp)
        b50, b99 = pacing_baseline()
        print(f'replay at rate 1, 1 kHz bag: lateness p50 {p50:.0f} us, p99 {p99:.0f} us over '
              f'{n} messages (target p99 < 1000 us: {"ok" if p99 < 1000 else "MISSED"})')
        print(f'  baseline, the same wait publishing nothing: p50 {b50:.0f} us, p99 {b99:.0f} us '
              f'(ratio p99 {p99 / max(b99, 1):.2f})')
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
