#!/usr/bin/env python3
"""
Benchmark: what /tf costs the main job, with and without it in the same run.

Runs ``bringup --lockstep`` (the main job's graph on its square, sigma = 3 cm, every step
answered before the next, so every run does the same work: the same RMS to the last
digit) in its own process, with the state publisher and the transforms (the default) and
with ``--no-tf`` as the baseline, in six alternated rounds, and prints the CPU time
(user + system, every thread) of the path in each, the process's as well, and the
median of the rounds' paired ratios.  At
real time the runs' CPU differed by 17-40 % between two runs of one configuration
(2026-12-18), more than the configurations did; a lockstep run has no idle polling and
no skipped states, and pairing the rounds takes the VM's slow spells out.
The nodes compose /tf only while someone subscribes it, so "with /tf" runs twice: alone,
and with a /tf subscriber in this process (as RViz or Foxglove would be; its own CPU is
not the main job's and is not counted).  Run: ``./run.sh bench tf``.
"""
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
from typing import NamedTuple

REPEATS = 6


class Run(NamedTuple):
    """One bringup run's figures."""

    path_cpu: float     # the path's CPU, s: bringup's own count, every thread
    rms: float          # its RMS tracking error, % of the body
    process_cpu: float  # the whole process's CPU, s: imports, discovery, teardown too


def run(extra, out_dir) -> Run:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    result = subprocess.run([sys.executable, '-m', 'asoc_ros.nodes.bringup', '--sigma-cm', '3',
                             '--seed', '1', '--lockstep', '--out-dir', out_dir, *extra],
                            capture_output=True, text=True, timeout=600)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        raise RuntimeError(result.stdout[-2000:] + result.stderr[-2000:])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    return Run(summary['cpu_s'], summary['rms_pct_body'], cpu)


class TfListener:
    """A /tf subscriber, on or off, spinning in a thread of this process; counts messages."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        rclpy.init()
        self.node = rclpy.create_node('tf_cost_listener')
        self.received = 0
        self.sub = None
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def listen(self, on: bool) -> None:
        from tf2_msgs.msg import TFMessage
        if on and self.sub is None:
            self.sub = self.node.create_subscription(TFMessage, '/tf', self._count, 100)
        elif not on and self.sub is not None:
            self.node.destroy_subscription(self.sub)
            self.sub = None

    def _count(self, msg) -> None:
        self.received += 1

    def close(self) -> None:
        import rclpy
        self.executor.shutdown(timeout_sec=2.0)
        # Joined before the node goes: a spin thread still in rcl's wait when the
        # interpreter exits aborts the process ("terminate called without an active
        # exception", seen once in four runs on 2026-12-24).
        self.thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
    configurations = [('without /tf (baseline)', ['--no-tf'], False),
                      ('with /tf, nobody subscribed', [], False),
                      ('with /tf and a subscriber', [], True)]
    runs = {label: [] for label, _, _ in configurations}
    listener = TfListener()
    received = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(REPEATS):  # alternated, so a slow spell of the VM hits all
                for i, (label, extra, subscribed) in enumerate(configurations):
                    listener.listen(subscribed)
                    before = listener.received
                    runs[label].append(run(extra, os.path.join(tmp, f'{i}_{k}')))
                    if subscribed:
                        received.append(listener.received - before)
    finally:
        listener.close()
    print(f'/tf messages the subscriber got per run: {received}')
    cpu = {}
    for label, results in runs.items():
        cpus = [r.path_cpu for r in results]
        cpu[label] = sum(cpus) / len(cpus)
        total = ', '.join(f'{r.process_cpu:.2f}' for r in results)
        rms = ', '.join(f'{r.rms:.2f}' for r in results)
        print(f'main job {label:23}: the path {cpu[label]:5.2f} s CPU mean of {len(cpus)} '
              f'({", ".join(f"{c:.2f}" for c in cpus)}; the process {total}); RMS {rms} %')
    base = cpu['without /tf (baseline)']
    baseline = [r.path_cpu for r in runs['without /tf (baseline)']]
    for label in ('with /tf, nobody subscribed', 'with /tf and a subscriber'):
        paired = sorted(r.path_cpu / b for r, b in zip(runs[label], baseline))
        median = statistics.median(paired)
        print(f'{label}: /tf costs {cpu[label] - base:+.2f} s CPU '
              f'({100 * (cpu[label] / base - 1):+.1f} %); rounds paired: '
              f'{", ".join(f"{100 * (q - 1):+.1f}" for q in paired)} %, median '
              f'{100 * (median - 1):+.1f} %')
    # Lockstep: the same floats whatever /tf costs, so a changed RMS is a changed run.
    same = len({round(r.rms, 9) for results in runs.values() for r in results}) == 1
    print(f'the same RMS in every run (lockstep): {"yes" if same else "NO"}')
    print('(the state publisher at 20 Hz, the odometry transforms and the sim ground truth '
          'at 100 Hz each)')
    # A subscriber that got nothing measured nothing: say so with the exit status.
    return 0 if base > 0 and same and all(n > 100 for n in received) else 1


if __name__ == '__main__':
    sys.exit(main())
