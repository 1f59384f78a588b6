"""
DDS stays on this host: the sockets of a running node (tier 3).

rmw_fastrtps in ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST mode adds a UDP transport of its
own with no interface restriction; config/fastdds_loopback.xml puts a loopback-only UDP
transport first, so every socket Fast DDS *receives* on (the RTPS ports of the domain,
below the kernel's ephemeral range) is bound to 127.0.0.1.  What remains elsewhere are
that extra transport's send sockets, on ephemeral ports, which Fast DDS never reads.

That mode also adds a shared-memory transport; the profile announces a UDP loopback
locator only, so a node opens no shared-memory port to receive on (Fast DDS 2.14's SHM
can leave a reader deaf after a kill -9, doc/safety.md).
"""
import os
import re
import subprocess
import sys

from conftest import REPO, udp_sockets, wait_for
import pytest

pytestmark = pytest.mark.e2e


def ephemeral_low() -> int:
    return int(open('/proc/sys/net/ipv4/ip_local_port_range').read().split()[0])


def shm_ports(pid: int) -> set[str]:
    """Fast DDS shared-memory ports the process has mapped or open (/dev/shm/fastrtps_port*)."""
    pattern = r'/dev/shm/(fastrtps_port\d+)'
    found = set(re.findall(pattern, open(f'/proc/{pid}/maps').read()))
    for fd in os.listdir(f'/proc/{pid}/fd'):
        try:
            found.update(re.findall(pattern, os.readlink(f'/proc/{pid}/fd/{fd}')))
        except OSError:  # closed meanwhile
            continue
    return found


def node_sockets(env) -> tuple[list[tuple[str, int]], set[str]]:
    """Return a running controller node's UDP sockets and shared-memory ports."""
    proc = subprocess.Popen([sys.executable, '-m', 'asoc_ros.nodes.controller'], cwd=REPO,
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        # Up once the domain's unicast discovery port (7400 + 250 d + 10) is bound.
        port = 7400 + 250 * int(env['ROS_DOMAIN_ID']) + 10
        assert wait_for(lambda: any(p == port for _, p in udp_sockets(proc.pid)), 20.0)
        return udp_sockets(proc.pid), shm_ports(proc.pid)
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
    sockets, ports = node_sockets(env)
    assert not ports, f'the node receives on shared memory: {ports}'
    receiving = [s for s in sockets if s[1] < low]
    assert receiving and all(address == '127.0.0.1' for address, _ in receiving), sockets
    elsewhere = [s for s in sockets if s[0] != '127.0.0.1']
    assert all(port >= low for _, port in elsewhere), sockets  # send-only sockets
    # Negative control: without the profile, Fast DDS receives on every interface, and
    # on a shared-memory port.
    bare = {k: v for k, v in env.items()
            if k not in ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')}
    sockets, ports = node_sockets(bare)
    assert any(address == '0.0.0.0' and port < low for address, port in sockets), sockets
    assert ports, 'the control failed: no shared-memory port without the profile'
