#!/usr/bin/env python3
"""
Benchmark: the real-time graph idle and beside a CPU-bound process (issue 11, item 6).

``bringup --rtf 1`` on the same configuration, once on an idle machine and once with
another process spinning on a core, beside the headless trial of the configuration and
``bringup --lockstep`` (the graph's own result, independent of scheduling), all in one
run.  Per row: RMS and its difference from the headless trial, the share of the sim's
joint states a wheel command answered before the next one (the sim's counts, as bringup
reports them), the share of the path follower's control ticks that got scored, and how
many states the sim skipped catching up after it was held up (it sends no bursts).
A row runs the loaded case again with bringup at a real-time priority (``--sched-fifo
50``, what ros2_control's controller manager asks for; the bench says when the system
refuses it), and one on rclpy's SingleThreadedExecutor instead of bringup's lean one
(``--executor rclpy``, the executor's baseline), and one taking and publishing every
message as rclpy builds it (``--typed-messages``, the baseline of
asoc_ros/nodes/views.py; its runs alternate with the default row's), and, idle and loaded,
one with every CPU kept out of idle by a SCHED_IDLE spinner (a halted vCPU wakes cold:
why real time costs more CPU than lockstep; alternated with the default row's runs), and,
loaded, one with every subscription of the step at QoS depth 1 instead of 10 (the ROS 2
``qos_overrides`` parameters: a node behind takes the newest message, not a backlog).
Two rows run the default and the typed messages at twice real time beside the process,
alternated: a 5 ms budget a step, a proxy for a VM twice as slow (headroom, not a
target).  Two rows run the launch file's layout instead of bringup's one process, idle
(the last row) and beside the CPU-bound process: every node a process of its own,
started together (issue 11 item 6 asks which wins; the sim says its counts when it
stops, from the graph's first command: the states before it are printed apart).  Every
run starts at t = 0, as the headless trial: bringup starts its sim once its graph is
matched, and the bench starts the launch layout's once every edge is discovered.  Rows
compare bringup's default order for the path (lockstep's, ``--order chain``) with the
controller answering each joint state at once (``--order sensor``).
The VM's own share comes from the same run: a process without ROS that sleeps 1 ms at a
time for as long as a run takes, idle, beside the CPU-bound process, and at SCHED_FIFO 50
beside it.  A gap between its wakes of more than 2 ms is time the machine gave it none;
per 10 ms period (the sim's joint-state period) it counts the periods that had less than
3 ms left (the graph's chain takes about that, doc/sim.md) and those that had none, in
which no graph could answer.
Target: >= 99 % of joint states answered in time at 100 Hz under load and the RMS within
15 % of headless.  Run: ``./run.sh bench realtime``.
"""
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time

from _launch_layout import launch_layout
from asoc_ros.closed_loop import run_trial, TAIL_S
from asoc_ros.nodes.bringup_options import parse_args, trial_config
from asoc_ros.path import square
from asoc_ros.robot_description import JointNames, RobotDescription

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

SIGMA_CM, SEED = 3.0, 0
RUNS = 3
LOADED_RUNS = 5  # issue 11 item 6: the RMS over 5 runs


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


def _idle_spin(cpu: int, stop) -> None:
    # Runs only when the CPU has nothing else to run (SCHED_IDLE: any other task preempts
    # it at once), so the VM never halts that vCPU (what "idle=poll" does in the kernel).
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    while not stop.is_set():
        for _ in range(100_000):
            pass


class KeptAwake:
    """One SCHED_IDLE spinner per CPU while in the block: no CPU of the machine idles."""

    def __enter__(self):
        self.stop = multiprocessing.Event()
        self.spinners = [multiprocessing.Process(target=_idle_spin, args=(cpu, self.stop),
                                                 daemon=True)
                         for cpu in sorted(os.sched_getaffinity(0))]
        for spinner in self.spinners:
            spinner.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop.set()
        for spinner in self.spinners:
            spinner.join(timeout=5)


def awake(*extra: str) -> dict:
    """Return :func:`bringup`'s report of a run with every CPU kept out of idle."""
    with KeptAwake():
        return bringup(*extra)


def _sleeper(seconds: float, fifo: bool, stall: float, conn) -> None:
    from asoc_ros.realtime import sched_fifo
    why = sched_fifo(50) if fifo else None
    wakes, end = [time.monotonic()], time.monotonic() + seconds
    while wakes[-1] < end:
        time.sleep(0.001 if stall <= 0 or len(wakes) != 100 else stall)
        wakes.append(time.monotonic())
    conn.send((wakes, why))


def vm_stalls(seconds: float, fifo: bool = False, stall: float = 0.0) -> tuple:
    """
    Return (% of 10 ms periods with < 3 ms left, % with none, longest gap in ms).

    A bare 1 kHz sleeper in a process of its own (SCHED_FIFO applies to it alone); a gap
    between its wakes of more than 2 ms is time the machine gave it none.  ``stall`` > 0
    makes its 100th sleep that long (the probe's negative control).
    """
    import numpy as np
    receive, send = multiprocessing.Pipe(duplex=False)
    probe = multiprocessing.Process(target=_sleeper, args=(seconds, fifo, stall, send))
    probe.start()
    wakes, why = receive.recv()
    probe.join(timeout=10)
    if why:
        print(f'note: the VM probe: {why}')
    t = np.asarray(wakes) - wakes[0]
    edges = np.arange(0.0, t[-1], 0.01)
    stalled = np.zeros(edges.size)
    for a, b in zip(t[:-1][np.diff(t) > 0.002], t[1:][np.diff(t) > 0.002]):
        # the gap [a, b) overlaps periods [edge, edge + 10 ms)
        first, last = int(a // 0.01), min(int(b // 0.01), edges.size - 1)
        for k in range(first, last + 1):
            stalled[k] += max(0.0, min(b, edges[k] + 0.01) - max(a, edges[k]))
    short = float(np.mean(stalled > 0.007) * 100)
    none = float(np.mean(stalled > 0.0095) * 100)
    return short, none, float(np.diff(t).max() * 1e3)


def bringup(*extra: str) -> dict:
    """Return the follower's report of one bringup run, with its summary and wall time."""
    with tempfile.TemporaryDirectory() as out:
        start = time.monotonic()
        result = subprocess.run(
            [sys.executable, '-m', 'asoc_ros.executables', 'bringup', '--sigma-cm',
             str(SIGMA_CM), '--seed', str(SEED), '--out-dir', out, '--no-tf', *extra],
            capture_output=True, text=True, timeout=600)
        if result.returncode != 0:
            raise RuntimeError(f'bringup {extra} failed:\n{result.stdout}\n{result.stderr}')
        report = json.load(open(os.path.join(out, 'report.json')))
    report['wall_s'] = time.monotonic() - start
    report['summary'] = json.loads(result.stdout.strip().splitlines()[-1])
    if 'running at normal priority' in result.stderr:
        print(f'note: {extra}: SCHED_FIFO refused, so that row ran at normal priority')
    return report


def depth_one() -> tuple:
    """``--ros-args`` giving every subscription of the chain's step depth 1 (default 10)."""
    names = JointNames(RobotDescription().num_modules)
    topics = ['/joint_states', '/imu/data', '/odom', '/terrain_inclination',
              '/cmd_vel_inertial', '/wheel_velocity_controller/commands',
              *(names.wrench_topic(k + 1) for k in range(names.num_modules))]
    args = ['--ros-args']
    for topic in topics:
        args += ['-p', f'qos_overrides.{topic}.subscription.depth:=1']
    return tuple(args)


def _verdict(reports: list, headless: float) -> str:
    answered = [r['summary']['answered_pct'] for r in reports]
    mean = sum(r['ground_truth']['rms_pct_body'] for r in reports) / len(reports)
    if None in answered:
        misses = ['answers not reported']
    else:
        misses = [] if min(answered) >= 99.0 else [f'{min(answered):.1f} % answered']
    if mean > 1.15 * headless:
        misses.append(f'RMS {(mean - headless) / headless * 100:+.1f} %')
    return 'met' if not misses else 'not met (' + ', '.join(misses) + ')'


def main() -> int:
    start = time.monotonic()
    args, _ = parse_args(['--sigma-cm', str(SIGMA_CM), '--seed', str(SEED)])
    headless = run_trial(trial_config(args)).metrics.rms_pct_body  # bringup's own trial
    # The same Python and physics without ROS: how fast the VM is in this run (it varies
    # 2-3x between spells, and a graph that takes 5 ms a period in one takes 9 in another).
    headless_s = time.monotonic() - start
    ticks = int(round((square().duration + TAIL_S) / 0.01)) + 1  # 100 Hz, both ends
    rows = [('lockstep', [bringup('--lockstep')])]
    seconds = ticks * 0.01  # as long as a run's path
    # The probe must see a stall it is given, or its 0 % would mean nothing.
    control = vm_stalls(1.0, stall=0.05)
    if control[1] < 3.0:
        raise RuntimeError(f'the VM probe missed a 50 ms stall it was given: {control}')
    probes = [('idle', vm_stalls(seconds))]
    # Idle, the graph's CPU goes up by half against lockstep's for the same work: the VM
    # halts a vCPU that idles, and the next period starts cold (doc/sim.md). The runs with
    # every CPU kept busy at SCHED_IDLE alternate with the default's.
    idle, kept = [], []
    for _ in range(RUNS):
        idle.append(bringup('--rtf', '1.0'))
        kept.append(awake('--rtf', '1.0'))
    rows += [('real time, idle', idle), ('  the same, the CPUs kept awake (alternated)', kept)]
    rows.append(('real time, idle, --order sensor', [bringup('--rtf', '1.0', '--order', 'sensor')
                                                     for _ in range(RUNS)]))
    loaded = []
    stop = multiprocessing.Event()
    hog = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
    hog.start()
    try:
        # The default and its baseline of typed messages alternate run by run, so that the
        # VM's drift between spells falls on both alike.
        default, typed, kept, shallow = [], [], [], []
        for _ in range(LOADED_RUNS):
            default.append(bringup('--rtf', '1.0'))
            typed.append(bringup('--rtf', '1.0', '--typed-messages'))
            kept.append(awake('--rtf', '1.0'))
            shallow.append(bringup('--rtf', '1.0', *depth_one()))
        rows.append(('real time, one CPU-bound process beside', default))
        loaded.append(rows[-1])
        for name, extra in (('  the same, --order sensor', ('--order', 'sensor')),
                            ('  the same, SCHED_FIFO 50', ('--sched-fifo', '50')),
                            ("  the same, rclpy's executor", ('--executor', 'rclpy'))):
            rows.append((name, [bringup('--rtf', '1.0', *extra) for _ in range(LOADED_RUNS)]))
            loaded.append(rows[-1])
        rows.append(('  the same, typed messages (alternated)', typed))
        loaded.append(rows[-1])
        rows.append(('  the same, the CPUs kept awake (alternated)', kept))
        loaded.append(rows[-1])
        rows.append(('  the same, subscription depth 1 (alternated)', shallow))
        loaded.append(rows[-1])
        # Headroom, not a target: twice real time halves a step's budget, as a VM twice as
        # slow would (the spells in which the default has missed item 6).
        fast, fast_typed = [], []
        for _ in range(RUNS):
            fast.append(bringup('--rtf', '2.0'))
            fast_typed.append(bringup('--rtf', '2.0', '--typed-messages'))
        rows.append(('  the same at 2x real time (5 ms a step)', fast))
        rows.append(('    typed messages (alternated)', fast_typed))
        rows.append(('  the same, every node its own process',
                     [launch_layout(SIGMA_CM, SEED, headless) for _ in range(LOADED_RUNS)]))
        loaded.append(rows[-1])
        probes.append(('beside the CPU-bound process', vm_stalls(seconds)))
        probes.append(('beside it, SCHED_FIFO 50', vm_stalls(seconds, fifo=True)))
    finally:
        stop.set()
        hog.join(timeout=5)
    layout = [launch_layout(SIGMA_CM, SEED, headless) for _ in range(RUNS)]
    rows.append(('real time, idle, every node its own process', layout))
    simulated = (ticks - 1) * 0.01
    print(f'sigma {SIGMA_CM} cm seed {SEED}; headless trial RMS {headless:.3f} % (baseline), '
          f'{headless_s:.1f} s of wall time for {simulated:.1f} s ({simulated / headless_s:.1f}x '
          f"real time: the VM's speed); {RUNS} real-time runs per row, {LOADED_RUNS} loaded")
    print(f'{"graph":<42} {"RMS % (each run)":>24} {"mean vs headless":>17} '
          f'{"answered in time":>22} {"follower ticks":>15} {"skipped":>8} '
          f'{"answer ms p50 / p99":>20} {"CPU s":>6}')
    for name, reports in rows:
        rms = [r['ground_truth']['rms_pct_body'] for r in reports]
        scored = [len(r['trace']['t']) / ticks * 100 for r in reports]
        answered = [r['summary']['answered_pct'] for r in reports]
        mean = sum(rms) / len(rms)
        told = (f'{min(answered):13.1f}-{max(answered):.1f}%' if None not in answered
                else f'{"not reported":>22}')
        # States the sim skipped catching up after a hold-up (all runs; sim_paced.py).
        skipped = [r['summary'].get('joint_states_skipped') for r in reports]
        skips = f'{sum(skipped):8d}' if None not in skipped else f'{"-":>8}'
        # How long after its joint state the wheel command came (the sim's wall clock):
        # the median run's median and the worst run's 99th percentile.
        p50 = [r['summary'].get('answer_ms_p50') for r in reports]
        p99 = [r['summary'].get('answer_ms_p99') for r in reports]
        late = (f'{sorted(p50)[len(p50) // 2]:9.1f} / {max(p99):.1f}' if None not in p50 + p99
                else f'{"not reported":>20}')
        # The graph process's CPU for the path (bringup's cpu_s), the median run's.
        cpu = [r['summary'].get('cpu_s') for r in reports]
        cpu_s = f'{sorted(cpu)[len(cpu) // 2]:6.2f}' if None not in cpu else f'{"-":>6}'
        print(f'{name:<42} {" ".join(f"{v:7.3f}" for v in rms):>24} '
              f'{(mean - headless) / headless * 100:+16.1f}% {told} '
              f'{min(scored):8.1f}-{max(scored):.1f}% {skips} {late:>20} {cpu_s}')
    for name, reports in rows:  # the launch layout's sim says it; bringup starts matched
        before = [r['summary'].get('states_before_command') for r in reports]
        if None not in before:
            print(f'{name.strip()}: {" / ".join(map(str, before))} joint states sent before '
                  'the first wheel command (the processes discovering one another), apart')
    print(f'the VM, a bare 1 kHz sleeper without ROS for {seconds:.1f} s (10 ms periods '
          'with < 3 ms left / with none; longest gap):')
    print(f'  {"its check, a 50 ms sleep in 1 s":<40} {control[0]:6.2f} % / {control[1]:5.2f} %; '
          f'{control[2]:5.1f} ms')
    for name, (short, none, gap) in probes:
        print(f'  {name:<40} {short:6.2f} % / {none:5.2f} %; {gap:5.1f} ms')
    for name, reports in loaded:
        print(f'target under load ({name.strip()}): >= 99 % answered in every run, mean RMS '
              f'within 15 % of headless: {_verdict(reports, headless)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
