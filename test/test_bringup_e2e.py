"""
Tier 3: the installed `bringup` (the main job) tracks the square on rough terrain.

In a module of its own so that no other graph shares the domain or the two cores with it.
"""
import json
import re
import subprocess

from conftest import sourced_env
import pytest

pytestmark = pytest.mark.e2e


def test_bringup_tracks_the_square_from_t_0_as_the_headless_trial(colcon_ws, tmp_path):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    env = sourced_env(colcon_ws)
    # At half real time: on 2026-12-17 the VM ran about 3x slower than before (controller
    # core 58.7 us against 19.4), and at real time the controller answered 61 % of joint
    # states (RMS 71.8 %) in 1 of 3 CI runs.  Keeping up with real time is measured by
    # bench/realtime_load.py; this test is about the main job working end to end.
    # At a real-time priority where the system grants it (the recorded run below is at
    # normal priority): granted or refused, it says which, and the run goes on.
    result = subprocess.run(
        [str(exe), '--sigma-cm', '3.0', '--seed', '1', '--rtf', '0.5',
         '--out-dir', str(tmp_path), '--sched-fifo', '10'],
        env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r'bringup: (SCHED_FIFO priority 10|.*refused.*normal priority)',
                     result.stderr), result.stderr
    assert 'order chain' in result.stdout, result.stdout  # the path's default order
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    report = json.loads((tmp_path / 'report.json').read_text())
    # The path starts at the sim's first state, t = 0, as the trial's does (it started a
    # second or more later before, after the follower's start_delay, which alone moved a
    # headless trial from 6.84 to 6.5-8.3 % depending on when).
    assert report['start_s'] == 0.0, report['start_s']
    # How close to the headless trial a real-time run comes is the VM's as much as the
    # code's (2026-12-17: 6.07 / 6.00 % against 5.95 % headless in two runs, 21.5 % with
    # 53.6 % of joint states answered in a slow spell of a CI run), so it is measured by
    # bench/realtime_load.py against the trial in the same run; here the main job works.
    assert summary['rms_pct_body'] < 25.0, summary
    assert (tmp_path / 'path.png').read_bytes()[:4] == b'\x89PNG'


def test_invalid_parameter_is_a_clear_error_not_a_traceback(colcon_ws):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'controller'
    result = subprocess.run([str(exe), '--ros-args', '-p', 'cmd_vel_timeout:=-1.0'],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=60)
    out = result.stdout + result.stderr
    assert result.returncode == 1, out
    assert 'cannot start' in out and 'cmd_vel_timeout' in out
    assert 'Traceback' not in out


def test_sched_fifo_is_refused_for_an_unpaced_sim_or_a_bad_priority(colcon_ws):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    for pace in (['--lockstep'], ['--rtf', '0']):
        result = subprocess.run([str(exe), '--sched-fifo', '50', *pace],
                                env=sourced_env(colcon_ws), capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 2, result.stdout + result.stderr
        assert '--sched-fifo is for a paced sim' in result.stderr
    result = subprocess.run([str(exe), '--sched-fifo', '100'], env=sourced_env(colcon_ws),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and 'a priority in [1, 99], got 100' in result.stderr
    assert 'Traceback' not in result.stderr


def test_chain_order_is_refused_for_a_recorded_or_teleop_run(colcon_ws):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    for other in (['--record'], ['--teleop']):
        result = subprocess.run([str(exe), '--order', 'chain', *other],
                                env=sourced_env(colcon_ws), capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 2, result.stdout + result.stderr
        assert '--order chain: not with --teleop or --record' in result.stderr
        assert 'Traceback' not in result.stderr


@pytest.fixture(scope='module')
def recorded_run(colcon_ws, tmp_path_factory):
    """
    Record one bringup run, shared by the bag and replay-as-regression tests.

    It uses the force-sensor terrain estimate, so all three replayed nodes compute.
    """
    out = tmp_path_factory.mktemp('recorded')
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    bag = out / 'run'
    # At half real time: the whole graph in one process beside the recorder's process at
    # real time on two cores dropped a quarter of its control ticks (867 of 1200 scored;
    # RMS 13-26 % against 8.6 % at rtf 0.5, 1195 ticks), and in 2 of 8 CI runs the fused
    # estimate then drifted 30 cm from MuJoCo's wheel.  What the bag tests check (readers,
    # replay as regression, /tf) does not depend on the pace; the sim's clock is in the bag.
    result = subprocess.run([str(exe), '--sigma-cm', '3.0', '--seed', '2', '--out-dir', str(out),
                             '--terrain-source', 'force', '--record', str(bag), '--rtf', '0.5'],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return bag, out / 'parameters.yaml'


def test_bringup_record_writes_a_bag_both_readers_open(recorded_run):
    from mcap_ros2.reader import read_ros2_messages
    from rosbags.highlevel import AnyReader
    bag, _ = recorded_run
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ('/joint_states', '/wheel_velocity_controller/commands', '/odom',
                  '/cmd_vel_inertial', '/clock', '/asoc_1/axle_wrench',
                  '/controller/input_journal'):
        assert counts.get(topic, 0) > 100, (topic, counts)
    mcap_count = sum(1 for _ in read_ros2_messages(str(bag / 'run_0.mcap')))
    assert mcap_count == sum(counts.values())


def offline(colcon_ws, bag, params, *extra, exe='regress'):
    """Return the installed `regress` (or `replay --offline`, the same check)."""
    path = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / exe
    flag = ['--offline'] if exe == 'replay' else []
    return subprocess.run([str(path), str(bag), *flag, '--ros-args', '--params-file',
                           str(params), *extra], env=sourced_env(colcon_ws),
                          capture_output=True, text=True, timeout=300)


def test_offline_replay_reproduces_the_recorded_run_bit_for_bit(colcon_ws, recorded_run):
    bag, params = recorded_run
    result = offline(colcon_ws, bag, params)
    assert result.returncode == 0, result.stdout + result.stderr
    rows = dict(re.findall(r'^  (/\S+): (.*)$', result.stdout, re.M))
    counts = {}
    for topic in ('/wheel_velocity_controller/commands', '/controller/cmd_vel_out', '/odom',
                  '/terrain_inclination'):
        reproduced, recorded, identical = map(int, re.match(
            r'(\d+) reproduced / (\d+) recorded, (\d+) bit-identical', rows[topic]).groups())
        assert reproduced == recorded == identical > 0, (topic, rows[topic])
        counts[topic] = recorded
    computations = {name: int(n) for name, n in
                    re.findall(r'^  (\w+): (\d+) computations replayed$', result.stdout, re.M)}
    # Every computation the controller's journal recorded gave one command, compared bit
    # for bit: the count is the run's own, whatever the machine's speed.
    assert counts['/wheel_velocity_controller/commands'] == computations['controller'] > 0
    assert 'input journals' in result.stdout


def test_offline_replay_catches_a_changed_parameter(colcon_ws, recorded_run):
    bag, params = recorded_run
    # The odometry without its robust weighting is a different estimator: the replay
    # must say so (this is what makes the check above able to fail).
    result = offline(colcon_ws, bag, params, '-p', 'robust_scale:=0.0', exe='replay')
    assert result.returncode == 1, result.stdout + result.stderr
    assert re.search(r'/odom: .* MISMATCH', result.stdout)
    assert 'NOT reproduced' in result.stdout


def behind(bag, out, burst_ns=200_000_000):
    """
    Copy a bag as a recorder that fell behind in its middle third would have logged it.

    It took messages in bursts, once every 200 ms (a CI run's recorder did, and the live
    replay paced by log time then had an answer for 778 of 1 088 commands).
    """
    import dataclasses
    from asoc_ros.bag.reader import read_messages
    from test_regression import write_bag
    messages = sorted(read_messages(bag), key=lambda m: m.log_time)
    first, last = messages[0].log_time, messages[-1].log_time
    lo, hi = first + (last - first) // 3, first + 2 * (last - first) // 3
    return write_bag(out, [dataclasses.replace(
        m, log_time=lo + ((m.log_time - lo) // burst_ns + 1) * burst_ns)
        if lo < m.log_time < hi else m for m in messages])


def test_replay_over_dds_into_live_nodes_reproduces_the_commands_closely(
        recorded_run, tmp_path):
    from asoc_ros.bag.live_replay import replay_live
    bag, params = recorded_run
    # Paced by the publishers' own times, so the recorder's bursts are not played.
    live = replay_live(behind(bag, tmp_path / 'behind'),
                       ['--ros-args', '--params-file', str(params)])
    print(live.summary())
    assert live.compared >= 0.95 * live.recorded, live
    # Measured p50 0.03-0.11 rad/s, p99 1.8-3.3 rad/s (wheel speeds reach 30 rad/s): the
    # live nodes keep up with every tick, where the recorded ones (one shared executor on
    # two cores beside the recorder) sometimes took a stale estimate or dropped a tick.
    assert live.p50_abs < 0.5, live.summary()
    assert live.p99_abs < 10.0, live.summary()


def test_recorded_tf_composes_map_odom_base_link_wheel_at_any_time(recorded_run):
    """REP-105 frames in the bag: map -> odom -> base_link -> asoc_1_wheel_1, latched URDF."""
    import numpy as np
    from recorded_frames import compose_wheel
    bag, _ = recorded_run
    frames = compose_wheel(bag)  # asserts the chain exact and complete at every sample
    print(frames.summary())
    assert np.percentile(frames.tilts, 95) < 0.5, frames.tilts  # the terrain's 2-4 degrees
    assert max(frames.heights) < 0.15, frames.heights  # the start's, on sigma = 3 cm
    # The estimate's own error (the main job's sensors, 1.0-1.1 cm mean on this seed; 4 cm
    # with 2 cm fixes and the wheels alone: doc/frames.md): a sanity bound that a frame
    # mix-up (map vs odom, a missing fix correction) exceeds by metres.  test_frames_e2e
    # holds the main job to 2 cm.
    assert np.median(frames.errors) < 0.15, frames.errors


def test_render_turns_the_recorded_run_into_a_video_of_the_robot_moving(
        colcon_ws, recorded_run, tmp_path):
    import imageio.v2 as imageio
    import numpy as np
    bag, _ = recorded_run
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'render'
    video = tmp_path / 'run.mp4'
    result = subprocess.run([str(exe), str(bag), '-o', str(video), '--fps', '4',
                             '--max-frames', '24', '--width', '320', '--height', '240',
                             '--frames', str(tmp_path / 'frames')],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r'24 frames in .* frames/s', result.stdout), result.stdout
    frames = [np.asarray(f, dtype=float) for f in imageio.mimread(video)]
    assert len(frames) == 24 and frames[0].shape == (240, 320, 3)
    pngs = sorted((tmp_path / 'frames').glob('frame_*.png'))
    assert len(pngs) == 24
    # The camera follows the robot across the terrain: once the follower starts (its 1 s
    # start delay after the first odom), each second looks different; no frame is blank.
    assert all(f.std() > 10.0 for f in frames)
    changes = [np.abs(a - b).mean() for a, b in zip(frames[8:-4:4], frames[12::4])]
    assert len(changes) == 3 and min(changes) > 2.0, changes
    not_a_run = tmp_path / 'empty'
    not_a_run.mkdir()
    bad = subprocess.run([str(exe), str(not_a_run), '-o', str(tmp_path / 'x.mp4')],
                         env=sourced_env(colcon_ws), capture_output=True, text=True,
                         timeout=120)
    assert bad.returncode == 1 and 'render:' in bad.stderr and 'Traceback' not in bad.stderr
