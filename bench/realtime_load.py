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
(``--executor rclpy``, the executor's baseline).  The last row is the launch file's
layout instead of bringup's one process: every node a process of its own, started
together (issue 11 item 6 asks which wins; the sim's counts are not reported across
processes).  Every run starts at t = 0, as the
headless trial: bringup starts its sim once its graph is matched, and the bench starts the
launch layout's once every edge is discovered.  Rows compare bringup's default order for
the path (lockstep's, ``--order chain``) with the controller answering each joint state
at once (``--order sensor``).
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
import signal
import subprocess
import sys
import tempfile
import threading
import time

from asoc_ros.closed_loop import run_trial, TAIL_S
from asoc_ros.nodes.bringup_options import (ACCELEROMETER_BIAS, FIX_NOISE, parse_args,
                                            trial_config)
from asoc_ros.path import square

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

SIGMA_CM, SEED = 3.0, 0
RUNS = 3
LOADED_RUNS = 5  # issue 11 item 6: the RMS over 5 runs


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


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


#: topic -> (publishing nodes, subscribing nodes) of the graph (bringup's, --no-tf).
EDGES = {
    '/clock': ({'sim'}, {'controller', 'odometry', 'path_follower', 'terrain_estimator'}),
    '/cmd_vel_inertial': ({'path_follower'}, {'controller'}),
    '/ground_truth/odom': ({'sim'}, {'path_follower'}),
    '/ground_truth/terrain_inclination': ({'sim'}, {'terrain_estimator'}),
    '/imu/data': ({'sim'}, {'odometry'}),
    '/joint_states': ({'sim'}, {'controller', 'odometry'}),
    '/odom': ({'odometry'}, {'controller', 'path_follower'}),
    '/position_fix': ({'sim'}, {'odometry'}),
    '/terrain_inclination': ({'terrain_estimator'}, {'controller', 'odometry'}),
    '/wheel_velocity_controller/commands': ({'controller'}, {'sim'}),
}


def start_when_connected(timeout: float = 60.0) -> None:
    """
    Unpause the launch layout's sim once every edge of the graph is discovered.

    Seen from a node of the bench's own, which is as close as another process gets to
    bringup's matching of its publishers and subscriptions.
    """
    from asoc_ros.nodes.graph_start import unpause
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import SetBool
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_start', context=context)
    try:
        deadline = time.monotonic() + timeout
        while True:
            missing = [topic for topic, (pubs, subs) in EDGES.items()
                       if not pubs <= {i.node_name for i in node.get_publishers_info_by_topic(
                           topic)} or not subs <= {i.node_name for i in
                                                   node.get_subscriptions_info_by_topic(topic)}]
            if not missing:
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f'the launch layout: {missing} not connected in {timeout} s')
            time.sleep(0.05)
        # The same call bringup makes (graph_start.unpause), with an executor spinning.
        client = node.create_client(SetBool, '/sim/pause')
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            unpause(client)
        finally:
            executor.shutdown(timeout_sec=2.0)
            spinner.join(timeout=5.0)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def _stop(procs: list) -> int:
    """
    Stop node processes one by one as ros2 launch does (SIGINT, then SIGKILL after 10 s).

    Returns how many had to be killed.  Stopped all at once, a node sometimes hangs for
    good in Fast DDS 2.14's participant teardown (its main thread in
    ``DomainParticipant::set_listener`` while a discovery thread waits on a lock; seen
    once on 2026-12-17, gdb backtraces in the issue's note).
    """
    killed = 0
    for proc in procs:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            killed += 1
    return killed


def launch_layout(headless: float) -> dict:
    """Return the follower's report of the graph run as the launch file runs it."""
    from asoc_ros.robot_description import load_robot_description
    from asoc_ros.sim.start import trial_parameters
    # What bringup tells its sim and its odometry (the trial's seeds, the settled start).
    trial = {node: [arg for name, value in params.items() for arg in ('-p', f'{name}:={value}')]
             for node, params in trial_parameters(load_robot_description(), SIGMA_CM / 100.0,
                                                  SEED).items()}
    sim_time = ['-p', 'use_sim_time:=true']
    with tempfile.TemporaryDirectory() as out:
        report = os.path.join(out, 'report.json')
        nodes = {
            # bringup's sensors, as the launch file gives them
            'sim': [*trial['sim'], '-p', 'real_time_factor:=1.0',
                    '-p', 'publish_ground_truth_tf:=false', '-p', 'start_paused:=true',
                    '-p', f'fix_position_noise:={FIX_NOISE}',
                    '-p', f'accel_bias_noise:={ACCELEROMETER_BIAS}'],
            # bringup's default order for the path (--order chain)
            'controller': [*sim_time, '-p', 'trigger:=cmd_vel'],
            'odometry': [*sim_time, '-p', 'publish_tf:=false', '-p', 'use_accelerometer:=true',
                         *trial['odometry']],
            # bringup's terrain source (the node's default is the force sensors)
            'terrain_estimator': [*sim_time, '-p', 'source:=ground_truth'],
            'path_follower': [*sim_time, '-p', 'origin_at_start:=false', '-p', 'origin_x:=0.0',
                              '-p', 'origin_y:=0.0', '-p', f'report_file:={report}',
                              '-p', 'start_delay:=0.0', '-p', 'trigger:=odom'],
        }
        start = time.monotonic()
        # Each node's log is kept for the run: a run in which the robot never moved (once,
        # 2026-12-24 02:16, 410.6 %) is said with what its nodes said.
        logs = {name: open(os.path.join(out, f'{name}.log'), 'w+') for name in nodes}
        procs = [subprocess.Popen([sys.executable, '-m', 'asoc_ros.executables', name,
                                   '--ros-args', *args], stdout=logs[name],
                                  stderr=subprocess.STDOUT) for name, args in nodes.items()]
        try:
            start_when_connected()  # at t = 0, as bringup and the trial start
            while time.monotonic() - start < 600:  # the follower writes it when done
                try:
                    with open(report) as f:
                        result = json.load(f)
                    break
                except (OSError, ValueError):
                    time.sleep(0.1)
            else:
                raise RuntimeError('the launch layout did not finish the path in 600 s')
        finally:
            stuck = _stop(procs)
            for log in logs.values():
                log.close()
        if result['ground_truth']['rms_pct_body'] > SUSPECT * headless:
            _print_logs(result['ground_truth']['rms_pct_body'], headless, out, nodes)
    if stuck:
        print(f'note: the launch layout: {stuck} of {len(procs)} node processes hung in Fast '
              "DDS's participant teardown and were killed (as ros2 launch escalates)")
    result['wall_s'] = time.monotonic() - start
    result['summary'] = {'answered_pct': None, 'joint_states_skipped': None,
                         'answer_ms_p50': None, 'answer_ms_p99': None}
    return result


#: A launch-layout run this many times the headless RMS is said with its nodes' logs: one
#: that never moves scores about 410 % on the square (once, 2026-12-24 02:16), and one
#: scored 39.2 % where 19 of 20 scored 1.2-1.7x headless (2026-12-24 14:20, scratch).
SUSPECT = 3.0


def _print_logs(rms: float, headless: float, folder: str, nodes) -> None:
    """Print what each node of a launch-layout run warned of (else its last lines)."""
    print(f'note: the launch layout scored {rms:.1f} %, {rms / headless:.1f}x the headless '
          'trial; its nodes said:')
    for name in nodes:
        with open(os.path.join(folder, f'{name}.log')) as f:
            lines = f.read().splitlines()
        said = [line for line in lines if 'WARN' in line or 'ERROR' in line][:5] or lines[-3:]
        print(f'  {name}: ' + ('\n    '.join(said) if said else '(nothing)'))


def _verdict(reports: list, headless: float) -> str:
    answered = [r['summary']['answered_pct'] for r in reports]
    mean = sum(r['ground_truth']['rms_pct_body'] for r in reports) / len(reports)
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
    for order, extra in (('', ()), (', --order sensor', ('--order', 'sensor'))):
        rows.append((f'real time, idle{order}', [bringup('--rtf', '1.0', *extra)
                                                 for _ in range(RUNS)]))
    loaded = []
    stop = multiprocessing.Event()
    hog = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
    hog.start()
    try:
        for name, extra in (('real time, one CPU-bound process beside', ()),
                            ('  the same, --order sensor', ('--order', 'sensor')),
                            ('  the same, SCHED_FIFO 50', ('--sched-fifo', '50')),
                            ("  the same, rclpy's executor", ('--executor', 'rclpy'))):
            rows.append((name, [bringup('--rtf', '1.0', *extra) for _ in range(LOADED_RUNS)]))
            loaded.append(rows[-1])
        probes.append(('beside the CPU-bound process', vm_stalls(seconds)))
        probes.append(('beside it, SCHED_FIFO 50', vm_stalls(seconds, fifo=True)))
    finally:
        stop.set()
        hog.join(timeout=5)
    layout = [launch_layout(headless) for _ in range(RUNS)]
    rows.append(('real time, idle, every node its own process', layout))
    simulated = (ticks - 1) * 0.01
    print(f'sigma {SIGMA_CM} cm seed {SEED}; headless trial RMS {headless:.3f} % (baseline), '
          f'{headless_s:.1f} s of wall time for {simulated:.1f} s ({simulated / headless_s:.1f}x '
          f"real time: the VM's speed); {RUNS} real-time runs per row, {LOADED_RUNS} loaded")
    print(f'{"graph":<42} {"RMS % (each run)":>24} {"mean vs headless":>17} '
          f'{"answered in time":>22} {"follower ticks":>15} {"skipped":>8} '
          f'{"answer ms p50 / p99":>20}')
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
        print(f'{name:<42} {" ".join(f"{v:7.3f}" for v in rms):>24} '
              f'{(mean - headless) / headless * 100:+16.1f}% {told} '
              f'{min(scored):8.1f}-{max(scored):.1f}% {skips} {late:>20}')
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
