#!/usr/bin/env python3
"""
Benchmark: recording throughput and replay timing.

1. Writer throughput: N serialized JointState messages (the sim's 16-joint message) into
   our BagWriter, beside rosbags' own rosbag2 writer (storage mcap) on the same bytes.
2. Recording over DDS: a publisher process sends JointState at increasing rates for 2 s
   each into the RecorderNode (run as `record` runs it: the lean executor, each callback
   taking its topic's backlog straight from the subscription); the highest rate recorded
   without loss, messages per second (target >= 10 000).  Baseline in the same run: the
   same node handed one message per callback by the executor.
3. A graph's load: 20 topics at 100 Hz each, published in four groups a millisecond
   apart every 10 ms (bringup's sim, odometry, controller and journals), for 5 s: the
   recorder process's CPU, % of one core, and what it recorded.  Baseline in the same
   run: the same recorder on rclpy's executor (``record --executor rclpy``).
4. Replay timing: a 1 kHz, 2 s bag played at rate 1; lateness of each publish against its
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


GRAPH_TALKER = r"""
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
topics, seconds = int(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('graph_talker')
pubs = [node.create_publisher(JointState, f'/graph_{i}',
                              QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        for i in range(topics)]
deadline = time.monotonic() + 15
while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < deadline:
    time.sleep(0.05)
time.sleep(0.5)
msg = JointState(name=[f'j{i}' for i in range(16)], position=[0.1] * 16)
groups = [pubs[g::4] for g in range(4)]
print('start', flush=True)
start, sent, tick = time.perf_counter(), 0, 0
while tick < seconds * 100:
    for g, group in enumerate(groups):  # four groups a millisecond apart
        delay = start + tick * 0.01 + g * 0.001 - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
        for pub in group:
            pub.publish(msg)
            sent += 1
    tick += 1
print('end', flush=True)
time.sleep(1.0)
print(sent)
"""


def _recorder(tmp: Path, name: str, topics, executor_kind: str = 'lean', drain: bool = True):
    from asoc_ros.bag.record import RecorderNode
    from asoc_ros.nodes.lean_executor import LeanExecutor
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    context = Context()
    rclpy.init(context=context)
    writer = BagWriter(tmp / name)
    recorder = RecorderNode(writer, topics=topics, drain_backlog=drain, context=context)
    kind = LeanExecutor if executor_kind == 'lean' else SingleThreadedExecutor
    executor = kind(context=context)
    executor.add_node(recorder)
    stop = threading.Event()
    thread = threading.Thread(target=recorder.spin, args=(executor, stop.is_set), daemon=True)
    thread.start()

    def finish():
        stop.set()
        thread.join(timeout=5)
        recorder.destroy_node()
        writer.close()
        context.try_shutdown()
    return writer, finish


def _recorded(writer, topics) -> int:
    return sum(writer.topics[t].count for t in topics if t in writer.topics)


def record_rate(tmp: Path, rate: float, seconds: float = 2.0, drain: bool = True):
    """
    Record what a talker process publishes as JointState at ``rate``.

    The recorder (this process, its own loop as `record` runs it) writes what arrives.
    Returns (rate sent, got, sent).
    """
    import subprocess
    writer, finish = _recorder(tmp, f'rec_{int(rate)}_{int(drain)}', ['/joint_states'],
                               drain=drain)
    talker = subprocess.run([sys.executable, '-c', TALKER, str(rate), str(seconds)],
                            capture_output=True, text=True, timeout=60)
    sent, achieved = talker.stdout.split()
    sent = int(sent)
    deadline = time.monotonic() + 5
    while _recorded(writer, ['/joint_states']) < sent and time.monotonic() < deadline:
        time.sleep(0.05)
    got = _recorded(writer, ['/joint_states'])
    finish()
    return float(achieved), got, sent


def graph_load(tmp: Path, executor_kind: str, run: int, topics: int = 20,
               seconds: float = 5.0):
    """Return (CPU % of one core while the talker published, recorded, sent)."""
    import resource
    import subprocess
    names = [f'/graph_{i}' for i in range(topics)]
    writer, finish = _recorder(tmp, f'graph_{executor_kind}_{run}', names, executor_kind)
    talker = subprocess.Popen([sys.executable, '-c', GRAPH_TALKER, str(topics), str(seconds)],
                              stdout=subprocess.PIPE, text=True)

    def cpu() -> float:
        use = resource.getrusage(resource.RUSAGE_SELF)
        return use.ru_utime + use.ru_stime
    assert talker.stdout.readline().strip() == 'start'
    cpu0, t0 = cpu(), time.monotonic()
    assert talker.stdout.readline().strip() == 'end'
    share = 100.0 * (cpu() - cpu0) / (time.monotonic() - t0)
    sent = int(talker.stdout.readline())
    talker.wait(timeout=30)
    deadline = time.monotonic() + 5
    while _recorded(writer, names) < sent and time.monotonic() < deadline:
        time.sleep(0.05)
    got = _recorded(writer, names)
    finish()
    return share, got, sent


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
        shares = {}
        for run, kind in enumerate(('lean', 'rclpy') * 2):  # alternated: the VM's phases
            share, got, sent = graph_load(tmp, kind, run)
            shares.setdefault(kind, []).append(share)
            print(f'  20 topics x 100 Hz for 5 s, {kind:>5} executor: recorder CPU '
                  f'{share:5.1f} % of a core, recorded {got}/{sent}'
                  f'{"" if got == sent else "  (loss)"}')
        lean, theirs = np.mean(shares['lean']), np.mean(shares['rclpy'])
        print(f"  recorder CPU under a graph's load: lean {lean:.1f} %, rclpy's executor "
              f'{theirs:.1f} % (ratio {lean / max(theirs, 1e-9):.2f})')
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
