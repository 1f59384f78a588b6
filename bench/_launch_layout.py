"""
The launch file's layout for ``bench realtime``: every node a process of its own.

``launch`` is not on PyPI, so the nodes are started as the launch file starts them, with
bringup's parameters for the path; the sim starts once every edge is discovered.  The
sim's counts of answered joint states come from what it logs when it stops.
"""
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time

from asoc_ros.nodes.bringup_options import ACCELEROMETER_BIAS, FIX_NOISE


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


def launch_layout(sigma_cm: float, seed: int, headless: float) -> dict:
    """Return the follower's report of the graph run as the launch file runs it."""
    from asoc_ros.robot_description import load_robot_description
    from asoc_ros.sim.start import trial_parameters
    # What bringup tells its sim and its odometry (the trial's seeds, the settled start).
    trial = {node: [arg for name, value in params.items() for arg in ('-p', f'{name}:={value}')]
             for node, params in trial_parameters(load_robot_description(), sigma_cm / 100.0,
                                                  seed).items()}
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
        with open(os.path.join(out, 'sim.log')) as f:
            summary = _answers(f.read())
        if result['ground_truth']['rms_pct_body'] > SUSPECT * headless:
            _print_logs(result['ground_truth']['rms_pct_body'], headless, out, nodes)
    if stuck:
        print(f'note: the launch layout: {stuck} of {len(procs)} node processes hung in Fast '
              "DDS's participant teardown and were killed (as ros2 launch escalates)")
    result['wall_s'] = time.monotonic() - start
    result['summary'] = summary
    return result


#: What the sim says of the graph's answers when it stops (SimNode.answer_summary).
_SAID = re.compile(r'([\d.]+) % of (\d+) joint states answered by a wheel command before the '
                   r'next one \((\d+) skipped, (\d+) sent before the first command\); the '
                   r'command came ([\d.]+|None) ms after its joint state \(median\), '
                   r'([\d.]+|None) ms')


def _answers(sim_log: str) -> dict:
    """Return the sim's counts as bringup reports them, from its log (None: not said)."""
    said = _SAID.search(sim_log)
    if said is None:
        print("note: the launch layout's sim did not say how its states were answered")
        return {'answered_pct': None, 'joint_states_skipped': None, 'answer_ms_p50': None,
                'answer_ms_p99': None}
    pct, sent, skipped, before, p50, p99 = said.groups()
    return {'answered_pct': float(pct), 'joint_states_sent': int(sent),
            'joint_states_skipped': int(skipped), 'states_before_command': int(before),
            'answer_ms_p50': None if p50 == 'None' else float(p50),
            'answer_ms_p99': None if p99 == 'None' else float(p99)}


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
