"""``ros2 run asoc_ros bringup``: the whole graph in one process (the main job).

sim, controller, odometry, terrain_estimator and path_follower (or, with ``--teleop``,
keyboard teleop) as node objects composed in one executor, every node but the sim on
``use_sim_time``.  They talk only over topics, exactly as when started one by one with
``ros2 run`` or ``launch/asoc_sim.launch.py``.  After the square it prints the RMS
tracking error and writes a PNG of desired vs actual path (like the paper's Fig. 10).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Optional, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.parameter import Parameter

from asoc_ros.cli import split_ros_args


def _params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def plot_report(report: dict, path: Path, title: str) -> Path:
    """Desired vs actual (and estimated) path from a path_follower report."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    trace = report['trace']
    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(*np.array(trace['desired']).T, 'k--', lw=1.5, label='desired')
    if trace['true'] and all(p is not None for p in trace['true']):
        gt = report['ground_truth']
        ax.plot(*np.array(trace['true']).T, lw=1.3,
                label=f'actual (RMS {gt["rms_pct_body"]:.1f} % body)')
    ax.plot(*np.array(trace['estimated']).T, ':', lw=1.0, label='odometry estimate')
    ax.set_aspect('equal'), ax.grid(alpha=0.3), ax.legend(loc='center', fontsize=8)
    ax.set_xlabel('x (m)'), ax.set_ylabel('y (m)'), ax.set_title(title, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_parameters(nodes, path: Path) -> Path:
    """Every parameter of ``nodes`` as a ``--params-file`` (what ``ros2 param dump``
    writes), so a run can be repeated, or replayed as a regression, with its settings."""
    import yaml
    out = {}
    for node in nodes:
        params: dict = {}
        for name, param in sorted(node.get_parameters_by_prefix('').items()):
            if name == 'use_sim_time':
                continue
            *parents, leaf = name.split('.')
            level = params
            for part in parents:
                level = level.setdefault(part, {})
            level[leaf] = param.value
        out[node.get_name()] = {'ros__parameters': params}
    path.write_text(yaml.safe_dump(out, sort_keys=False))
    return path


def start_when_recording(sim, recorder: subprocess.Popen, timeout: float = 30.0) -> None:
    """Unpauses the sim (its ``~/pause`` service) once the recorder subscribes to every
    topic of the graph, so the bag holds the run from its first message -- which replay as
    regression needs, since the nodes' state is built from all of it."""
    from std_srvs.srv import SetBool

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
    client = sim.create_client(SetBool, '~/pause')
    if not client.wait_for_service(timeout_sec=10.0):
        raise RuntimeError('the sim ~/pause service does not answer')
    future = client.call_async(SetBool.Request(data=False))
    deadline = time.monotonic() + 10.0
    while not future.done() and time.monotonic() < deadline:
        time.sleep(0.01)
    sim.destroy_client(client)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros bringup``."""
    parser = argparse.ArgumentParser(prog='bringup', description=__doc__.split('\n')[0])
    parser.add_argument('--sigma-cm', type=float, default=3.0, help='terrain roughness, cm')
    parser.add_argument('--seed', type=int, default=0, help='terrain seed')
    parser.add_argument('--teleop', action='store_true',
                        help='keyboard teleop instead of the path (needs a terminal)')
    parser.add_argument('--rtf', type=float, default=1.0,
                        help='real-time factor of the sim (default 1.0)')
    parser.add_argument('--terrain-source', choices=('ground_truth', 'force'),
                        default='ground_truth',
                        help="terrain angles: the sim's ground truth (the paper's perfect "
                             'knowledge) or the force-sensor estimator')
    parser.add_argument('--no-terrain', action='store_true',
                        help='controller and odometry assume flat terrain')
    parser.add_argument('--no-position-fix', action='store_true',
                        help='dead reckoning only (no 0.5 Hz absolute position)')
    parser.add_argument('--out-dir', type=Path, default=Path('out/bringup'))
    parser.add_argument('--record', type=Path, nargs='?', const=Path('auto'), default=None,
                        metavar='BAG', help='record every topic of the run to a bag '
                        '(default name out-dir/rosbag2_<time>)')
    parser.add_argument('--timeout', type=float, default=120.0,
                        help='wall-clock limit for the path run, s')
    own, ros_args = split_ros_args(argv)
    args = parser.parse_args(own)
    if not (0.0 <= args.sigma_cm <= 50.0) or args.rtf < 0.0:
        parser.error('--sigma-cm must be in [0, 50] and --rtf >= 0')

    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.odometry import OdometryNode
    from asoc_ros.nodes.path_follower import PathFollowerNode
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    from asoc_ros.nodes.sim import SimNode

    rclpy.init(args=['bringup', *ros_args])
    nodes = []
    executors: list[tuple[SingleThreadedExecutor, threading.Thread]] = []
    status = 0
    try:
        nodes.append(SimNode(parameter_overrides=_params(
            **{'terrain.sigma': args.sigma_cm / 100.0, 'terrain.seed': args.seed,
               'real_time_factor': args.rtf, 'start_paused': args.record is not None})))
        sim_time = _params(use_sim_time=True)
        terrain = not args.no_terrain
        # Recorded runs carry the input journals that make replay-as-regression exact.
        journal = _params(publish_input_journal=args.record is not None)
        estimators = [
            ControllerNode(parameter_overrides=sim_time + journal + _params(
                terrain_compensation=terrain, trigger='joint_states')),
            OdometryNode(parameter_overrides=sim_time + journal + _params(
                terrain_compensation=terrain, use_position_fix=not args.no_position_fix)),
            TerrainEstimatorNode(parameter_overrides=sim_time + journal + _params(
                source=args.terrain_source))]
        nodes.extend(estimators)
        args.out_dir.mkdir(parents=True, exist_ok=True)
        params_file = write_parameters(estimators, args.out_dir / 'parameters.yaml')
        follower = None
        if not args.teleop:
            report_file = args.out_dir / 'report.json'
            follower = PathFollowerNode(parameter_overrides=sim_time + _params(
                report_file=str(report_file)))
            nodes.append(follower)
        recorder = None
        if args.record is not None:
            # Recording is a process of its own, as `ros2 bag record` would be: it takes
            # every message of every topic and must not steal the control loop's time.
            from asoc_ros.bag.record import default_name
            bag = args.out_dir / default_name() if args.record == Path('auto') else args.record
            recorder = subprocess.Popen([sys.executable, '-m', 'asoc_ros.bag.record', '-a',
                                         '--use-sim-time', '-o', str(bag)])
            print(f'bringup: recording to {bag}; replay it as a regression with\n'
                  f'  replay {bag} --offline --ros-args --params-file {params_file}')
        if args.teleop:
            from asoc_ros.nodes.teleop import TeleopNode
            nodes.append(TeleopNode())
        # One single-threaded executor in one thread for the whole graph: measured, it
        # beats one executor thread per node (GIL contention) and rclpy's
        # multi-threaded executor (which starves timers).
        executor = SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        executors.append((executor, spinner))
        if recorder is not None:
            start_when_recording(nodes[0], recorder)
        if args.teleop:
            nodes[-1].run_keyboard()  # returns on Ctrl-C
            return 0
        deadline = time.monotonic() + args.timeout
        while rclpy.ok() and not follower.finished and time.monotonic() < deadline:
            time.sleep(0.1)
        if not follower.finished:
            print(f'bringup: the path did not finish within {args.timeout} s', file=sys.stderr)
            return 1
        report = json.loads(report_file.read_text())
        scored = report.get('ground_truth', report['odom'])
        png = plot_report(report, args.out_dir / 'path.png',
                          f'Square at {report["speed_mps"]} m/s on sigma = {args.sigma_cm} cm '
                          f'terrain (seed {args.seed})')
        print(f'RMS tracking error: {scored["rms_pct_body"]:.2f} % of body length '
              f'(contour {scored["contour_rms_pct_body"]:.2f} %, max '
              f'{scored["max_pct_body"]:.1f} %), sigma {args.sigma_cm} cm, terrain '
              f'{"off" if args.no_terrain else args.terrain_source}, position fix '
              f'{"off" if args.no_position_fix else "0.5 Hz"}')
        print(f'Path plot: {png}')
        print(json.dumps({'rms_pct_body': scored['rms_pct_body'],
                          'contour_rms_pct_body': scored['contour_rms_pct_body']}))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, rclpy.exceptions.ParameterException) as exc:
        print(f'bringup: cannot start: {exc}', file=sys.stderr)
        status = 1
    finally:
        for executor, spinner in executors:
            executor.shutdown(timeout_sec=2.0)
            # Joined before any node is destroyed: a spin thread still inside rcl's wait
            # when the interpreter exits aborts the process ("terminate called ...").
            spinner.join(timeout=5.0)
        if 'recorder' in locals() and recorder is not None:
            recorder.send_signal(signal.SIGINT)  # the recorder finalises the bag
            try:
                recorder.wait(timeout=30)
            except subprocess.TimeoutExpired:
                recorder.kill()
                recorder.wait()
            if recorder.returncode not in (0, -signal.SIGINT):
                # Killed, or it died: keep what reached the disk (like `ros2 bag reindex`).
                from asoc_ros.bag.format import BagError
                from asoc_ros.bag.repair import reindex
                try:
                    count = reindex(bag)['rosbag2_bagfile_information']['message_count']
                    print(f'bringup: the recorder ended with {recorder.returncode}; '
                          f'reindexed {bag}: {count} messages kept', file=sys.stderr)
                except (BagError, OSError) as exc:
                    print(f'bringup: the recorder ended with {recorder.returncode} and '
                          f'{bag} cannot be reindexed: {exc}', file=sys.stderr)
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
