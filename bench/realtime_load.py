#!/usr/bin/env python3
"""
Benchmark: the real-time graph idle and beside a CPU-bound process (issue 11, item 6).

``bringup --rtf 1`` on the same configuration, once on an idle machine and once with
another process spinning on a core, beside the headless trial of the configuration and
``bringup --lockstep`` (the graph's own result, independent of scheduling), all in one
run.  Per row: RMS and its difference from the headless trial, the share of the sim's
joint states a wheel command answered before the next one (the sim's counts, as bringup
reports them), and the share of the path follower's control ticks that got scored.
A row runs the loaded case again with bringup at a real-time priority (``--sched-fifo
50``, what ros2_control's controller manager asks for; the bench says when the system
refuses it).  The last row is the launch file's layout instead of bringup's one process:
every node a process of its own, started together (issue 11 item 6 asks which wins; the
sim's counts are not reported across processes).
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
from types import SimpleNamespace

from asoc_ros.experiments import run_trial, TAIL_S, TrialConfig
from asoc_ros.path import square
from asoc_ros.planning import PlannerConfig

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))

SIGMA_CM, SEED = 3.0, 0
RUNS = 3


def _spin(stop) -> None:
    while not stop.is_set():
        sum(i * i for i in range(10_000))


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


def launch_layout() -> dict:
    """Return the follower's report of the graph run as the launch file runs it."""
    from asoc_ros.nodes.graph_start import settled_start
    from asoc_ros.robot_description import load_robot_description
    from asoc_ros.sim.world import SimConfig
    from asoc_ros.terrain import TerrainConfig
    sim = SimpleNamespace(robot=load_robot_description(), params=SimpleNamespace(
        physics=SimConfig(), terrain=TerrainConfig(sigma=SIGMA_CM / 100.0, seed=SEED),
        start_x=0.0, start_y=0.0, start_yaw=0.0))
    x0, y0, yaw0 = settled_start(sim)  # what bringup tells its odometry
    sim_time = ['-p', 'use_sim_time:=true']
    with tempfile.TemporaryDirectory() as out:
        report = os.path.join(out, 'report.json')
        nodes = {
            'sim': ['-p', f'terrain.sigma:={SIGMA_CM / 100.0}', '-p', f'terrain.seed:={SEED}',
                    '-p', f'noise_seed:={1000 + SEED}', '-p', f'fix_seed:={2000 + SEED}',
                    '-p', 'real_time_factor:=1.0', '-p', 'publish_ground_truth_tf:=false'],
            'controller': [*sim_time, '-p', 'trigger:=joint_states'],
            'odometry': [*sim_time, '-p', 'publish_tf:=false', '-p', f'initial_x:={x0}',
                         '-p', f'initial_y:={y0}', '-p', f'initial_yaw:={yaw0}'],
            'terrain_estimator': sim_time,
            'path_follower': [*sim_time, '-p', 'origin_at_start:=false', '-p', 'origin_x:=0.0',
                              '-p', 'origin_y:=0.0', '-p', f'report_file:={report}'],
        }
        start = time.monotonic()
        procs = [subprocess.Popen([sys.executable, '-m', 'asoc_ros.executables', name,
                                   '--ros-args', *args], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL) for name, args in nodes.items()]
        try:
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
            for proc in procs:
                proc.terminate()
            for proc in procs:
                proc.wait(timeout=30)
    result['wall_s'] = time.monotonic() - start
    result['summary'] = {'answered_pct': None}
    return result


def main() -> int:
    planned = PlannerConfig().acceleration
    headless = run_trial(TrialConfig(sigma_cm=SIGMA_CM, seed=SEED,
                                     planner_acceleration=planned)).metrics.rms_pct_body
    ticks = int(round((square().duration + TAIL_S) / 0.01)) + 1  # 100 Hz, both ends
    rows = [('lockstep', [bringup('--lockstep')])]
    rows.append(('real time, idle', [bringup('--rtf', '1.0') for _ in range(RUNS)]))
    stop = multiprocessing.Event()
    hog = multiprocessing.Process(target=_spin, args=(stop,), daemon=True)
    hog.start()
    try:
        rows.append(('real time, one CPU-bound process beside',
                     [bringup('--rtf', '1.0') for _ in range(RUNS)]))
        rows.append(('  the same, bringup at SCHED_FIFO 50',
                     [bringup('--rtf', '1.0', '--sched-fifo', '50') for _ in range(RUNS)]))
    finally:
        stop.set()
        hog.join(timeout=5)
    layout = [launch_layout() for _ in range(RUNS)]
    rows.append(('real time, idle, every node its own process', layout))
    print(f'sigma {SIGMA_CM} cm seed {SEED}; headless trial RMS {headless:.3f} % (baseline); '
          f'{RUNS} real-time runs per row')
    print(f'{"graph":<42} {"RMS % (each run)":>24} {"mean vs headless":>17} '
          f'{"answered in time":>22} {"follower ticks":>15}')
    for name, reports in rows:
        rms = [r['ground_truth']['rms_pct_body'] for r in reports]
        scored = [len(r['trace']['t']) / ticks * 100 for r in reports]
        answered = [r['summary']['answered_pct'] for r in reports]
        mean = sum(rms) / len(rms)
        told = (f'{min(answered):13.1f}-{max(answered):.1f}%' if None not in answered
                else f'{"not reported":>22}')
        print(f'{name:<42} {" ".join(f"{v:7.3f}" for v in rms):>24} '
              f'{(mean - headless) / headless * 100:+16.1f}% {told} '
              f'{min(scored):8.1f}-{max(scored):.1f}%')
    return 0


if __name__ == '__main__':
    sys.exit(main())
