"""
``ros2 run asoc_ros bringup``: the whole graph in one process (the main job).

sim, controller, odometry, terrain_estimator and path_follower (or, with ``--teleop``,
keyboard teleop) as node objects composed in one executor, every node but the sim on
``use_sim_time``.  They talk only over topics, exactly as when started one by one with
``ros2 run`` or ``launch/asoc_sim.launch.py``.  After the square it prints the RMS
tracking error and writes a PNG of desired vs actual path (like the paper's Fig. 10).

``--seed S`` seeds terrain, sensor noise and fixes as ``experiments`` seeds its trial S.
With ``--lockstep`` the sim steps only when the graph has answered (sim ``lockstep``,
controller ``trigger: cmd_vel``, follower ``trigger: odom``): as fast as the CPUs allow,
and the same RMS in every run, that of the headless trial of the same configuration.
At real time the path keeps that order too (``--order chain``, measured the most
faithful to the trial); ``--teleop`` and ``--record`` run ``--order sensor``.  Every run
starts paused and is started once the graph is connected, so its path begins at t = 0 as
the headless trial's does.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
import sys
import threading
import time
from typing import Optional, Sequence

from asoc_ros.node_parameters import FollowerTrigger, Trigger
from asoc_ros.nodes import views
from asoc_ros.nodes.bringup_options import parse_args
from asoc_ros.nodes.graph_start import (
    odometry_start_of, overruled_ros_args, Recorder, start_when_recording, unpause,
    wait_for_graph
)
from asoc_ros.nodes.lean_executor import LeanExecutor
from asoc_ros.nodes.main import (
    drop_qos_event_handlers, freeze_startup_objects, share_clock, teardown_deadline,
    warm_log_callers
)
from asoc_ros.plots import plot_paths
from asoc_ros.realtime import sched_fifo
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter


def _params(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def plot_report(report: dict, path: Path, title: str) -> Path:
    """Desired vs actual (and estimated) path from a path_follower report."""
    trace = report['trace']
    curves = []
    if trace['true']:
        curves.append((trace['true'], f'actual (RMS {report["ground_truth"]["rms_pct_body"]:.1f}'
                       ' % body)', '-'))
    curves.append((trace['estimated'], 'odometry estimate', ':'))
    return plot_paths(trace['desired'], curves, path, title)


def write_parameters(nodes, path: Path) -> Path:
    """
    Return every parameter of ``nodes`` as a ``--params-file``.

    It is what ``ros2 param dump`` writes, so a run can be repeated, or replayed as a
    regression, with its settings.
    """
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


@dataclasses.dataclass
class Graph:
    """The nodes of one bringup, by role."""

    sim: Node
    estimators: list[Node]  # controller, odometry, terrain estimator (replayed by regress)
    follower: Optional[Node] = None
    teleop: Optional[Node] = None
    state_publisher: Optional[Node] = None
    pause_client: Optional[object] = None  # the sim's ~/pause, for a start on a condition

    @property
    def nodes(self) -> list[Node]:
        return [self.sim, *self.estimators] + [
            n for n in (self.follower, self.teleop, self.state_publisher) if n]


def make_graph(args: argparse.Namespace) -> Graph:
    """Return the node objects bringup composes, configured from its options."""
    from asoc_ros.nodes.controller import ControllerNode
    from asoc_ros.nodes.odometry import OdometryNode
    from asoc_ros.nodes.path_follower import PathFollowerNode
    from asoc_ros.nodes.sim import SimNode
    from asoc_ros.nodes.terrain_estimator import TerrainEstimatorNode
    from asoc_ros.sim.start import sim_parameters
    lockstep = args.lockstep
    chained = args.order == 'chain'  # parse_args resolved auto (lockstep: always chain)
    # The seeds of closed_loop.run_trial for trial `seed`: the same run, headless or not.
    sim = SimNode(parameter_overrides=_params(
        **sim_parameters(args.sigma_cm / 100.0, args.seed),
        **{'real_time_factor': args.rtf, 'lockstep': lockstep,
           # Started once the graph is connected: the run starts at t = 0 as the
           # headless trial's does, whatever discovery took.
           'start_paused': True,
           'publish_ground_truth_tf': not args.no_tf,
           'accel_bias_noise': args.accelerometer or 0.0,
           'fix_position_noise': args.fix_noise}))
    from std_srvs.srv import SetBool
    graph = Graph(sim, [], pause_client=sim.create_client(SetBool, '~/pause'))
    sim_time = _params(use_sim_time=True)
    terrain = not args.no_terrain
    # Recorded runs carry the input journals that make replay-as-regression exact.
    journal = _params(publish_input_journal=args.record is not None)
    try:
        trigger = Trigger.CMD_VEL if chained else Trigger.JOINT_STATES
        graph.estimators.append(ControllerNode(parameter_overrides=sim_time + journal + _params(
            terrain_compensation=terrain, trigger=trigger.value)))
        graph.estimators.append(OdometryNode(parameter_overrides=sim_time + journal + _params(
            terrain_compensation=terrain, use_position_fix=not args.no_position_fix,
            publish_tf=not args.no_tf, use_accelerometer=args.accelerometer is not None,
            **odometry_start_of(sim))))
        if not args.no_tf:
            from asoc_ros.nodes.state_publisher import StatePublisherNode
            graph.state_publisher = StatePublisherNode(parameter_overrides=sim_time)
        graph.estimators.append(TerrainEstimatorNode(
            parameter_overrides=sim_time + journal + _params(source=args.terrain_source)))
        if args.teleop:
            from asoc_ros.nodes.teleop import TeleopNode
            graph.teleop = TeleopNode()
        else:
            chain = _params(trigger=FollowerTrigger.ODOM.value) if chained else []
            # The path starts where and when the robot was put (the first odom, t = 0),
            # as the headless trial's does: a second's rest first would shift the fixes
            # and the noise against the corners (headless, 1.2 s later: 6.84 -> 8.30 %).
            where = sim.params
            graph.follower = PathFollowerNode(parameter_overrides=sim_time + chain + _params(
                origin_at_start=False, origin_x=where.start_x, origin_y=where.start_y,
                report_file=str(args.out_dir / 'report.json'), start_delay=0.0,
                **{'planner.acceleration': args.planner}))
    except Exception:
        for node in reversed(graph.nodes):  # the sim's physics thread stops with it
            node.destroy_node()
        raise
    return graph


def report_square(follower, args: argparse.Namespace, sim=None) -> int:
    """Wait for the path to finish; prints the RMS error, writes the plot."""
    start, cpu0 = time.monotonic(), time.process_time()  # the process's CPU: every thread's
    # The sim's own counts (what it sent and got over the topics), for the report only.
    sent0, got0, skipped0 = (sim.joint_states_sent, sim.answered_in_time,
                             sim.joint_states_skipped) if sim else (0, 0, 0)
    latency0 = list(sim.answer_latency.counts) if sim else None
    while rclpy.ok() and not follower.finished and time.monotonic() < start + args.timeout:
        time.sleep(0.02)
    wall, cpu = time.monotonic() - start, time.process_time() - cpu0
    sent, got, skipped = (sim.joint_states_sent - sent0, sim.answered_in_time - got0,
                          sim.joint_states_skipped - skipped0) if sim else (0, 0, 0)
    answered = min(100.0, 100.0 * got / sent) if sent else 0.0
    p50, p99 = sim.answer_latency.percentiles((50, 99), latency0) if sim else (None, None)
    if not follower.finished:
        print(f'bringup: the path did not finish within {args.timeout} s', file=sys.stderr)
        return 1
    report = json.loads((args.out_dir / 'report.json').read_text())
    scored = report.get('ground_truth', report['odom'])
    png = plot_report(report, args.out_dir / 'path.png',
                      f'Square at {report["speed_mps"]} m/s on sigma = {args.sigma_cm} cm '
                      f'terrain (seed {args.seed})')
    print(f'RMS tracking error: {scored["rms_pct_body"]:.2f} % of body length '
          f'(contour {scored["contour_rms_pct_body"]:.2f} %, max '
          f'{scored["max_pct_body"]:.1f} %), sigma {args.sigma_cm} cm, terrain '
          f'{"off" if args.no_terrain else args.terrain_source}, position fix '
          f'{"off" if args.no_position_fix else f"0.5 Hz, {args.fix_noise * 100:g} cm std"}, '
          'velocity ' + ('from the wheels' if args.accelerometer is None else
                         f'wheels and IMU (accelerometer bias {args.accelerometer:g} m/s^2)'))
    simulated = report['trace']['t'][-1] if report['trace']['t'] else 0.0
    print(f'{simulated:.1f} s of sim time in {wall:.1f} s of wall time, {cpu:.1f} s of CPU '
          f'({simulated / max(wall, 1e-9):.2f}x real time'
          f'{", lockstep" if args.lockstep else ", order " + args.order}); '
          f'{answered:.1f} % of {sent} joint '
          'states answered by a wheel command before the next one'
          f'{f" ({skipped} skipped while the sim caught up)" if skipped else ""}; the '
          f'command came {p50} ms after its joint state (median), {p99} ms (99th percentile)')
    print(f'Path plot: {png}')
    print(json.dumps({'rms_pct_body': scored['rms_pct_body'],
                      'contour_rms_pct_body': scored['contour_rms_pct_body'],
                      'answered_pct': round(answered, 2), 'joint_states_sent': sent,
                      'joint_states_skipped': skipped, 'answer_ms_p50': p50,
                      'answer_ms_p99': p99, 'cpu_s': round(cpu, 3), 'wall_s': round(wall, 3)}))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros bringup``."""
    args, ros_args = parse_args(argv)
    if args.sched_fifo:
        # Before rclpy.init: DDS's threads, the sim's and the executor's inherit it.
        why = sched_fifo(args.sched_fifo)
        print(f'bringup: {why}; running at normal priority' if why else
              f'bringup: SCHED_FIFO priority {args.sched_fifo}', file=sys.stderr)
    rclpy.init(args=['bringup', *ros_args])
    graph: Optional[Graph] = None
    recorder: Optional[Recorder] = None
    executor = spinner = None
    status = 0
    try:
        views.ENABLED = not args.typed_messages  # read as the nodes subscribe and publish
        graph = make_graph(args)
        for line in (line for node in graph.nodes for line in overruled_ros_args(node)):
            print(f'bringup: {line}', file=sys.stderr)
        args.out_dir.mkdir(parents=True, exist_ok=True)
        params_file = write_parameters(graph.estimators, args.out_dir / 'parameters.yaml')
        if args.record is not None:
            from asoc_ros.bag.record import default_name
            recorder = Recorder(args.out_dir / default_name() if args.record == Path('auto')
                                else args.record, args.executor)
            print(f'bringup: recording to {recorder.bag}; replay it as a regression with\n'
                  f'  regress {recorder.bag} --ros-args --params-file {params_file}')
        # One single-threaded executor in one thread for the whole graph: measured, it
        # beats one executor thread per node (GIL contention) and rclpy's
        # multi-threaded executor (which starves timers).
        executor = LeanExecutor() if args.executor == 'lean' else SingleThreadedExecutor()
        share_clock(graph.sim, graph.nodes)  # one /clock subscription, not five
        for node in graph.nodes:
            drop_qos_event_handlers(node)
            executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        # Every node hears the sim's first joint state, as in the headless trial.
        missing = wait_for_graph(graph.nodes)
        if missing:
            raise RuntimeError(f'{missing} not matched after 10 s')
        warm_log_callers()  # the sim logs at start, but the graph must not rely on it
        freeze_startup_objects()  # before the run: no full collection pauses it
        if recorder is not None:
            start_when_recording(graph.sim, graph.pause_client, recorder.process)
        else:
            unpause(graph.pause_client)
        if graph.teleop is not None:
            graph.teleop.run_keyboard()  # returns on Ctrl-C
        else:
            status = report_square(graph.follower, args, graph.sim)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, RuntimeError, rclpy.exceptions.ParameterException) as exc:
        print(f'bringup: cannot start: {exc}', file=sys.stderr)
        status = 1
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=2.0)
            # Joined before any node is destroyed: a spin thread still inside rcl's wait
            # when the interpreter exits aborts the process ("terminate called ...").
            spinner.join(timeout=5.0)
        if recorder is not None:
            recorder.stop()
        with teardown_deadline():
            for node in reversed(graph.nodes if graph else []):
                node.destroy_node()
            rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
