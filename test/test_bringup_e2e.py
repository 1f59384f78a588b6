"""Tier 3: the installed `bringup` (the main job) tracks the square on rough terrain.

In a module of its own so that no other graph shares the domain or the two cores with it.
"""
import json
import subprocess

from conftest import sourced_env


def test_bringup_tracks_the_square_on_rough_terrain(colcon_ws, tmp_path):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    env = sourced_env(colcon_ws)
    result = subprocess.run(
        [str(exe), '--sigma-cm', '3.0', '--seed', '1', '--rtf', '1.0',
         '--out-dir', str(tmp_path)],
        env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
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


def test_bringup_record_writes_a_bag_both_readers_open(colcon_ws, tmp_path):
    from rosbags.highlevel import AnyReader
    from mcap_ros2.reader import read_ros2_messages
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros' / 'bringup'
    bag = tmp_path / 'run'
    result = subprocess.run([str(exe), '--sigma-cm', '0', '--out-dir', str(tmp_path),
                             '--record', str(bag)],
                            env=sourced_env(colcon_ws), capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ('/joint_states', '/wheel_velocity_controller/commands', '/odom',
                  '/cmd_vel_inertial', '/clock', '/asoc_1/axle_wrench'):
        assert counts.get(topic, 0) > 100, (topic, counts)
    mcap_count = sum(1 for _ in read_ros2_messages(str(bag / 'run_0.mcap')))
    assert mcap_count == sum(counts.values())
