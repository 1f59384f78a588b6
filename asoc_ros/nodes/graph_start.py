"""
How bringup starts its graph: on conditions, not on sleeps.

A lockstep run starts once every publisher of the graph has matched its subscribers, a
recorded one once the recorder is on every topic; both by calling the sim's ``~/pause``
service, as any client would.  The recorder runs as a process of its own.
"""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Sequence

from rclpy.node import Node
from rclpy.parameter import Parameter


def start_when_recording(sim, pause_client, recorder: subprocess.Popen,
                         timeout: float = 30.0) -> None:
    """
    Unpause the sim once the recorder subscribes to every topic of the graph.

    The sim's ``~/pause`` service is called so the bag holds the run from its first
    message -- which replay as regression needs, since the nodes' state is built from all
    of it.
    """
    from asoc_ros.bag.record import IMPLICIT
    deadline = time.monotonic() + timeout
    waiting: list[str] = []
    while time.monotonic() < deadline and recorder.poll() is None:
        waiting = [topic for topic, _ in sim.get_topic_names_and_types()
                   if topic not in IMPLICIT and not any(
                       info.node_name == 'recorder'
                       for info in sim.get_subscriptions_info_by_topic(topic))]
        if not waiting:
            break
        time.sleep(0.1)
    if waiting:
        print(f'bringup: the recorder is not on {waiting[:3]}... after {timeout} s; '
              'starting anyway (the bag will miss the start)', file=sys.stderr)
    unpause(pause_client)


def wait_for_graph(nodes: Sequence[Node], timeout: float = 10.0) -> list[str]:
    """
    Wait until every topic between ``nodes`` is matched, on both sides.

    Each publisher must see every subscription of its topic among ``nodes`` and each such
    subscription every publisher (matching is not symmetric in time: a message sent when
    only the writer has matched is lost).  A lockstep run must not start before, since a
    first joint state that a node missed would change the run.  Returns the topics still
    unmatched at the timeout (empty: all).
    """
    subs: dict[str, list] = {}
    pubs: dict[str, list] = {}
    for node in nodes:
        for sub in node.subscriptions:
            subs.setdefault(sub.topic_name, []).append(sub)
        for pub in node.publishers:
            pubs.setdefault(pub.topic_name, []).append(pub)
    edges = [(topic, pubs[topic], subs[topic]) for topic in subs if topic in pubs]
    deadline = time.monotonic() + timeout
    while True:
        missing = [topic for topic, writers, readers in edges
                   if any(w.get_subscription_count() < len(readers) for w in writers)
                   or any(r.get_publisher_count() < len(writers) for r in readers)]
        if not missing or time.monotonic() > deadline:
            return missing
        time.sleep(0.02)


def unpause(client) -> None:
    """
    Call the sim's ``~/pause`` service with false, as any client would.

    ``client`` is made with the graph, before the executor spins.
    """
    from std_srvs.srv import SetBool
    if not client.wait_for_service(timeout_sec=10.0):
        raise RuntimeError('the sim ~/pause service does not answer')
    future = client.call_async(SetBool.Request(data=False))
    deadline = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    if not future.done() or not future.result().success:
        raise RuntimeError('the sim did not start: ~/pause false '
                           + (f'said {future.result().message!r}' if future.done()
                              else 'got no answer in 10 s'))


def odometry_start_of(sim) -> dict:
    """
    Return the odometry's ``initial_*`` parameters for the sim node's start.

    From the sim's parameters, by a world of its own (:mod:`asoc_ros.sim.start`), not by
    reaching into the running sim.
    """
    from asoc_ros.sim.start import odometry_start
    p = sim.params
    return odometry_start(sim.robot, p.physics, p.terrain, p.start_x, p.start_y, p.start_yaw)


class Recorder:
    """
    Run ``record -a`` as a process of its own, as ``ros2 bag record`` would be.

    It takes every message of every topic and must not steal the control loop's time.
    """

    def __init__(self, bag: Path, executor: str = 'lean') -> None:
        self.bag = bag
        self.process = subprocess.Popen([sys.executable, '-m', 'asoc_ros.bag.record', '-a',
                                         '--use-sim-time', '--executor', executor,
                                         '-o', str(bag)])

    def stop(self) -> None:
        """
        Stop the recorder with SIGINT (it finalises the bag).

        A recorder that died or had to be killed gets its bag reindexed, keeping what reached
        the disk.
        """
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        code = self.process.returncode
        if code in (0, -signal.SIGINT):
            return
        from asoc_ros.bag.format import BagError
        from asoc_ros.bag.repair import reindex
        try:
            count = reindex(self.bag)['rosbag2_bagfile_information']['message_count']
            print(f'bringup: the recorder ended with {code}; reindexed {self.bag}: {count} '
                  'messages kept', file=sys.stderr)
        except (BagError, OSError) as exc:
            print(f'bringup: the recorder ended with {code} and {self.bag} cannot be '
                  f'reindexed: {exc}', file=sys.stderr)


def overruled_ros_args(node: Node) -> list[str]:
    """
    Return a line for each parameter ``--ros-args`` gave ``node`` that bringup overrules.

    bringup configures its nodes from its own options through their constructors, and
    rclpy applies those after ``--ros-args`` and params files: ``-p
    controller:trigger:=timer`` beside ``--lockstep`` would be dropped without a word
    (lockstep needs the controller on its velocity commands).  Any parameter bringup does
    not set takes the ``--ros-args`` value as usual.
    """
    with node.handle:  # what the node's --ros-args and params files gave it
        given = node.handle.get_parameters(Parameter)
    lines = []
    for name, param in sorted(given.items()):
        if node.has_parameter(name):
            used = node.get_parameter(name).value
            if _plain(used) != _plain(param.value):
                lines.append(f"{node.get_name()}: {name} is {_plain(used)!r}, as bringup's "
                             f'options set it; --ros-args gave {_plain(param.value)!r}, '
                             'not used')
    return lines


def _plain(value):
    # rclpy gives arrays as array.array or numpy arrays: compared and printed as lists.
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        return value
    return list(value)
