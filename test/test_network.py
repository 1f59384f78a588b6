"""
DDS stays on this host: the sockets of a running node (tier 3).

rmw_fastrtps in ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST mode adds a UDP transport of its
own with no interface restriction; config/fastdds_loopback.xml puts a loopback-only UDP
transport first, so every socket Fast DDS *receives* on (the RTPS ports of the domain,
below the kernel's ephemeral range) is bound to 127.0.0.1.  What remains elsewhere are
that extra transport's send sockets, on ephemeral ports, which Fast DDS never reads.
"""
import os
import re
import subprocess
import sys

from conftest import REPO, wait_for
import pytest

pytestmark = pytest.mark.e2e


def ephemeral_low() -> int:
    return int(open('/proc/sys/net/ipv4/ip_local_port_range').read().split()[0])


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every UDP socket the process holds (from `ss -uapn`)."""
    out = subprocess.run(['ss', '-uapnH'], capture_output=True, text=True).stdout
    found = []
    for line in out.splitlines():
        if f'pid={pid},' in line:
            address, port = line.split()[3].rsplit(':', 1)
            found.append((address.strip('[]'), int(port)))
    return found


def node_sockets(env) -> list[tuple[str, int]]:
    proc = subprocess.Popen([sys.executable, '-m', 'asoc_ros.nodes.controller'], cwd=REPO,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # Up once the domain's unicast discovery port (7400 + 250 d + 10) is bound.
        port = 7400 + 250 * int(env['ROS_DOMAIN_ID']) + 10
        assert wait_for(lambda: any(p == port for _, p in udp_sockets(proc.pid)), 20.0)
        return udp_sockets(proc.pid)
    finally:
        proc.terminate()
        proc.wait(timeout=20)


@pytest.mark.skipif(subprocess.run(['which', 'ss'], capture_output=True).returncode != 0,
                    reason='needs ss (iproute2)')
def test_a_node_receives_on_loopback_only():
    env = dict(os.environ)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
    assert re.search(r'fastdds_loopback\.xml$', env['FASTRTPS_DEFAULT_PROFILES_FILE'])
    low = ephemeral_low()
    sockets = node_sockets(env)
    receiving = [s for s in sockets if s[1] < low]
    assert receiving and all(address == '127.0.0.1' for address, _ in receiving), sockets
    elsewhere = [s for s in sockets if s[0] != '127.0.0.1']
    assert all(port >= low for _, port in elsewhere), sockets  # send-only sockets
    # Negative control: without the profile, Fast DDS receives on every interface.
    bare = {k: v for k, v in env.items()
            if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')}
    assert any(address == '0.0.0.0' and port < low for address, port in node_sockets(bare))
