#!/usr/bin/env python3
"""
Benchmark: does a subscriber killed with -9 freeze the publisher? UDP against shared memory.

A paced sim (real time) publishes ``/joint_states`` at 100 Hz to a listener process, which
writes each arrival time to a file.  A controller process subscribes, lives 2.5 s and is
killed with -9, again and again.  Every pause of more than 0.5 s between two arrivals is
a freeze of the sim's publishing (doc/sim.md).

Rows: ``config/fastdds_loopback.xml`` as shipped (the nodes announce a UDP loopback
locator only, so their data goes over UDP), and as the baseline the same profile without
that locator list, which lets rmw_fastrtps's shared-memory transport carry the data (the
profile before 2026-12-18).  Rounds alternate the two.  The baseline's freezes are rare
(2 of 105 kills on 2026-12-18, by the probe this bench came from): a run in which it shows
none says nothing about either row, and the bench says so.
Run: ``./run.sh bench kill_freeze`` (about 8 minutes).
"""
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parent.parent
PROFILE = REPO / 'config' / 'fastdds_loopback.xml'
KILLS = int(os.environ.get('ASOC_BENCH_KILLS', '25'))  # per round and profile
ROUNDS = 2
PAUSE_S = 0.5

LISTENER = """
import sys, time
import rclpy
from sensor_msgs.msg import JointState
rclpy.init()
node = rclpy.create_node('freeze_probe')
out = open(sys.argv[1], 'w', buffering=1)
node.create_subscription(JointState, '/joint_states',
                         lambda _: out.write(f'{time.monotonic():.4f}\\n'), 100)
try:
    rclpy.spin(node)
except BaseException:
    pass
"""


def shared_memory_profile(folder: Path) -> Path:
    """Write the shipped profile without its unicast locator list (the baseline)."""
    text = re.sub(r'\s*<defaultUnicastLocatorList>.*?</defaultUnicastLocatorList>', '',
                  PROFILE.read_text(), flags=re.S)
    assert 'defaultUnicastLocatorList' not in text
    path = folder / 'shared_memory.xml'
    path.write_text(text)
    return path


def node(name, env, *args):
    return subprocess.Popen([sys.executable, '-m', f'asoc_ros.nodes.{name}', '--ros-args',
                             *args], cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


def round_of_kills(profile: Path, domain: int, folder: Path) -> dict:
    """Kill a controller ``KILLS`` times beside a paced sim; return the pauses seen."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), FASTRTPS_DEFAULT_PROFILES_FILE=str(profile),
               FASTDDS_DEFAULT_PROFILES_FILE=str(profile))
    arrivals = folder / f'arrivals_{domain}.txt'
    sim = node('sim', env, '-p', 'real_time_factor:=1.0')
    listener = subprocess.Popen([sys.executable, '-c', LISTENER, str(arrivals)], env=env,
                                stderr=subprocess.DEVNULL)
    kills = []
    try:
        deadline = time.monotonic() + 60.0
        while not (arrivals.exists() and arrivals.stat().st_size > 1000):
            if time.monotonic() > deadline:
                raise RuntimeError('the listener heard no joint states in 60 s')
            time.sleep(0.1)
        for _ in range(KILLS):
            controller = node('controller', env, '-p', 'use_sim_time:=true',
                              '-p', 'trigger:=joint_states')
            time.sleep(2.5)
            kills.append(time.monotonic())
            controller.kill()
            controller.wait()
            time.sleep(2.0)
    finally:
        for proc in (sim, listener):
            proc.kill()
            proc.wait()
    times = [float(x) for x in arrivals.read_text().split()]
    times = [t for t in times if t >= kills[0] - 3.0]
    pauses = [b - a for a, b in zip(times, times[1:]) if b - a > PAUSE_S]
    return {'kills': len(kills), 'arrivals': len(times), 'pauses': pauses}


def main() -> int:
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    domain = 1 + os.getpid() % 100
    totals = {'UDP (shipped profile)': [], 'shared memory (baseline)': []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        profiles = {'UDP (shipped profile)': PROFILE,
                    'shared memory (baseline)': shared_memory_profile(folder)}
        order = list(profiles)
        for k in range(ROUNDS):
            for name in (order if k % 2 == 0 else order[::-1]):
                domain = domain % 230 + 1  # a graph of its own for every round
                result = round_of_kills(profiles[name], domain, folder)
                totals[name].append(result)
                pauses = ', '.join(f'{p:.2f}' for p in result['pauses']) or 'none'
                print(f'round {k + 1}, {name}: {result["kills"]} kills, '
                      f'{result["arrivals"]} joint states, pauses > {PAUSE_S} s: {pauses}',
                      flush=True)
    for name, results in totals.items():
        kills = sum(r['kills'] for r in results)
        pauses = [p for r in results for p in r['pauses']]
        longest = max(pauses, default=0.0)
        print(f'{name}: {len(pauses)} freezes in {kills} kills, longest {longest:.2f} s')
    if not any(r['pauses'] for r in totals['shared memory (baseline)']):
        print('the baseline froze in no kill this run: this run cannot tell the rows apart')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
