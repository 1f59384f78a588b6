"""
Fault injection on bags (tier 3: files, processes).

A flipped byte in each chunk, a full disk (a small tmpfs where the machine allows
mounting one), corrupt metadata, and the command lines around them.
"""
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from asoc_ros.bag.format import BagError
from asoc_ros.bag.reader import read_messages, scan
from asoc_ros.bag.repair import reindex
from conftest import REPO, sourced_env, Spinner, wait_for
from mcap.reader import make_reader
import pytest
from sensor_msgs.msg import JointState
from test_bag import read_both, write_sample

pytestmark = pytest.mark.e2e
TOTAL = 4000  # write_sample(n=2000): two topics


def chunk_spans(file: Path):
    """(start, length, last log time) of every chunk, from the file's own summary."""
    with open(file, 'rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        spans = []
        for index in summary.chunk_indexes:
            spans.append((index.chunk_start_offset, index.chunk_length,
                          index.message_end_time))
    return spans


def damaged_copy(src: Path, dst: Path, offset: int, nbytes: int = 16) -> None:
    dst.mkdir()
    data = bytearray((src / f'{src.name}_0.mcap').read_bytes())
    for i in range(offset, offset + nbytes):
        data[i] ^= 0xFF
    (dst / f'{dst.name}_0.mcap').write_bytes(bytes(data))


def test_a_flipped_chunk_is_skipped_and_everything_after_it_recovered(tmp_path, caplog):
    good = tmp_path / 'good'
    write_sample(good, n=2000, chunk_size=16_384)
    spans = chunk_spans(good / 'good_0.mcap')
    assert len(spans) >= 6
    everything = list(read_messages(good))
    for k, (start, length, end) in enumerate(spans):
        bag = tmp_path / f'bad{k}'
        # 16 bytes in the middle of the chunk (inside the compressed records, or the
        # record's own header for a short one): its CRC or zstd frame fails.
        damaged_copy(good, bag, start + length // 2)
        caplog.clear()
        with caplog.at_level('WARNING', logger='asoc_ros.bag'):
            survivors = list(read_messages(bag))
        result = scan(bag / f'{bag.name}_0.mcap')
        assert result.bad_chunks == 1 and result.lost_exact, k
        assert 0 < result.lost < TOTAL / 2 and len(survivors) + result.lost == TOTAL, k
        assert len(caplog.records) == 1 and 'messages lost' in caplog.records[0].getMessage()
        # Every message after the damaged chunk is there.
        after = [(m.topic, m.sequence) for m in everything if m.log_time > end]
        assert set(after) <= {(m.topic, m.sequence) for m in survivors}
        # reindex verifies every chunk even though the summary is intact, and rewrites.
        meta = reindex(bag)['rosbag2_bagfile_information']
        assert meta['message_count'] == len(survivors)
        assert (bag / f'{bag.name}_0.mcap.damaged').is_file()
        assert scan(bag / f'{bag.name}_0.mcap').intact
        counts, _, decoded, mcap_counts = read_both(bag)
        assert sum(counts.values()) == sum(mcap_counts.values()) == decoded == len(survivors)
    # A second reindex of a repaired bag changes nothing, and never overwrites .damaged.
    damaged = (bag / f'{bag.name}_0.mcap.damaged').read_bytes()
    reindex(bag)
    assert (bag / f'{bag.name}_0.mcap.damaged').read_bytes() == damaged
    assert not (bag / f'{bag.name}_0.mcap.damaged.1').exists()


def test_a_broken_record_length_is_skipped_to_the_next_chunk(tmp_path):
    good = tmp_path / 'good'
    write_sample(good, n=2000, chunk_size=16_384)
    start, _, _ = chunk_spans(good / 'good_0.mcap')[2]
    bag = tmp_path / 'bad'
    damaged_copy(good, bag, start + 1, nbytes=8)  # the chunk record's length field
    result = scan(bag / 'bad_0.mcap')
    assert result.bad_chunks == 1 and 0 < result.lost and \
        len(result.messages) + result.lost == TOTAL


@pytest.fixture
def tmpfs(tmp_path):
    """
    Mount a small (2 MiB) tmpfs; skipped where mounting is not allowed.

    /dev/full tests cover the full disk there.
    """
    mount = tmp_path / 'tmpfs'
    mount.mkdir()
    if subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(mount)],
                      capture_output=True).returncode != 0:
        pytest.skip('cannot mount a tmpfs here')
    yield mount
    subprocess.run(['umount', '-l', str(mount)], check=False)


def fill(directory: Path) -> Path:
    """Fill a file system up to the last byte."""
    filler = directory / 'filler'
    with open(filler, 'wb') as out:
        try:
            while True:
                out.write(b'\0' * 65536)
                out.flush()
        except OSError:
            pass
    try:
        with open(filler, 'ab') as out:
            while True:
                out.write(b'\0')
                out.flush()
    except OSError:
        pass
    return filler


def test_a_repair_that_cannot_finish_leaves_the_original_untouched(tmp_path, tmpfs):
    src = tmp_path / 'run'
    write_sample(src, n=2000, chunk_size=16_384)
    data = (src / 'run_0.mcap').read_bytes()
    bag = tmpfs / 'run'
    bag.mkdir()
    (bag / 'run_0.mcap').write_bytes(data[: len(data) * 2 // 3])  # a SIGKILL mid-write
    cut = (bag / 'run_0.mcap').read_bytes()
    kept = len(scan(bag / 'run_0.mcap').messages)
    filler = fill(tmpfs)
    for _ in range(2):  # twice: the second must not make it worse
        with pytest.raises(BagError, match='original is untouched'):
            reindex(bag)
        assert (bag / 'run_0.mcap').read_bytes() == cut
        assert sorted(p.name for p in bag.iterdir()) == ['run_0.mcap']
    filler.unlink()
    meta = reindex(bag)['rosbag2_bagfile_information']
    assert meta['message_count'] == kept


def test_the_recorder_exits_by_itself_on_a_full_disk(ros_context, tmpfs):
    import rclpy
    talker = rclpy.create_node('full_disk_talker', context=ros_context)
    pub = talker.create_publisher(JointState, '/filler', 10)
    spinner = Spinner(ros_context, talker)
    bag = tmpfs / 'bag'
    rec = subprocess.Popen([sys.executable, '-m', 'asoc_ros.bag.record', '/filler', '-o',
                            str(bag)], cwd=REPO, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        assert wait_for(lambda: pub.get_subscription_count() > 0, 20.0)
        big = JointState(name=['x'], position=list(map(float, os.urandom(20_000))))
        deadline = time.monotonic() + 60.0
        while rec.poll() is None and time.monotonic() < deadline:
            pub.publish(big)  # incompressible, ~160 kB each: the 2 MiB fill in seconds
            time.sleep(0.01)
        assert rec.poll() == 1, 'the recorder did not stop by itself'
        out, err = rec.communicate(timeout=10)
        lines = [line for line in err.splitlines() if line.strip() and '[INFO]' not in line]
        assert len(lines) == 1 and 'No space left' in lines[0] and '--reindex' in lines[0], err
    finally:
        if rec.poll() is None:
            rec.kill()
        spinner.stop()


def test_corrupt_metadata_is_a_warning_and_the_mcap_files_are_read(tmp_path, caplog):
    bag = tmp_path / 'run'
    write_sample(bag, n=100)
    for text in ('rosbag2_bagfile_information: [', 'rosbag2_bagfile_information:\n  vers'):
        (bag / 'metadata.yaml').write_text(text)
        caplog.clear()
        with caplog.at_level('WARNING', logger='asoc_ros.bag'):
            assert len(list(read_messages(bag))) == 200
        assert any('using the .mcap files' in r.getMessage() for r in caplog.records)


def run(module, *args, timeout=60):
    return subprocess.run([sys.executable, '-m', module, *args], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)


def test_ros_args_pass_through_and_a_failed_start_leaves_nothing(tmp_path):
    bag = tmp_path / 'rec'
    result = run('asoc_ros.bag.record', '-a', '-o', str(bag), '--duration', '1',
                 '--ros-args', '-r', '__node:=recorder_x')
    assert result.returncode == 0 and 'Traceback' not in result.stderr, result.stderr
    assert (bag / 'metadata.yaml').is_file()
    played = tmp_path / 'sample'
    write_sample(played, n=50)
    result = run('asoc_ros.bag.replay', str(played), '-r', '20', '--ros-args', '-r',
                 '__node:=player_x')
    assert result.returncode == 0 and 'published 100 of 100' in result.stdout, result.stderr
    result = run('asoc_ros.bag.replay', str(played), '-r', '20', '--by-publish-time')
    assert result.returncode == 0 and 'published 100 of 100' in result.stdout, result.stderr
    result = run('asoc_ros.bag.replay', str(played), '--by-publish-time', '--clock')
    assert result.returncode == 2 and 'not with --by-publish-time' in result.stderr
    bad_params = tmp_path / 'params.yaml'
    bad_params.write_text('controller: [ros__parameters\n')
    failed = tmp_path / 'never'
    result = run('asoc_ros.bag.record', '-a', '-o', str(failed), '--ros-args',
                 '--params-file', str(bad_params))
    assert result.returncode != 0 and not failed.exists()
    assert 'Traceback' not in result.stderr
    for module in ('asoc_ros.nodes.controller', 'asoc_ros.nodes.sim'):
        result = run(module, '--ros-args', '--params-file', str(bad_params))
        assert result.returncode == 1 and 'Traceback' not in result.stderr, result.stderr
        assert 'cannot start' in result.stderr
        assert len(result.stderr.strip().splitlines()) <= 2  # rcl's own line, and ours


def test_installed_recorder_finalises_on_sigint_and_survives_sigkill(colcon_ws, tmp_path):
    exe = colcon_ws / 'install' / 'asoc_ros' / 'lib' / 'asoc_ros'
    env = sourced_env(colcon_ws)
    sim = subprocess.Popen([str(exe / 'sim'), '--ros-args', '-p', 'real_time_factor:=1.0'],
                           env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        for name, sig in (('interrupted', signal.SIGINT), ('killed', signal.SIGKILL)):
            bag = tmp_path / name
            rec = subprocess.Popen([str(exe / 'record'), '-a', '-o', str(bag)], env=env,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            time.sleep(6.0)  # discovery, then a few seconds of 100 Hz topics
            rec.send_signal(sig)
            out, _ = rec.communicate(timeout=30)
            if sig == signal.SIGINT:
                assert rec.returncode == 0, out
                assert 'Traceback' not in out
                counts, types, decoded, mcap_counts = read_both(bag)
                assert counts == mcap_counts and counts['/joint_states'] > 100
                assert types['/joint_states'] == 'sensor_msgs/msg/JointState'
            else:
                assert not (bag / 'metadata.yaml').exists()
                result = subprocess.run([str(exe / 'record'), '--reindex', str(bag)], env=env,
                                        capture_output=True, text=True, timeout=60)
                assert result.returncode == 0, result.stderr
                counts, _, decoded, mcap_counts = read_both(bag)
                assert counts == mcap_counts and counts['/joint_states'] > 0
    finally:
        sim.terminate()
        sim.wait(timeout=30)
