"""
Test-wide set-up: keep DDS on loopback, on a domain of this run's own.

Set here, at import, so that it holds before anything imports rclpy, however pytest is
started (./run.sh test, .ci/run, or plain `python -m pytest`).
"""
import itertools
import os
from pathlib import Path
import re
import shutil
import subprocess
import sys
import threading
import time

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# A domain of our own (1..100) unless the caller chose one, so parallel runs don't mix.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
# Fast DDS receives on 127.0.0.1 only (test_network checks the sockets).
LOOPBACK_PROFILE = str(Path(__file__).resolve().parent.parent / 'config' / 'fastdds_loopback.xml')
os.environ.setdefault('FASTRTPS_DEFAULT_PROFILES_FILE', LOOPBACK_PROFILE)
os.environ.setdefault('FASTDDS_DEFAULT_PROFILES_FILE', LOOPBACK_PROFILE)
# Inherited by every process a test starts: how the stray check below finds them.
os.environ.setdefault('ASOC_TEST_SESSION', str(os.getpid()))
if os.environ.get('VIRTUAL_ENV') and not os.environ.get('AMENT_PREFIX_PATH'):
    os.environ['AMENT_PREFIX_PATH'] = os.environ['VIRTUAL_ENV']

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

PACKAGE_FILES = ('package.xml', 'setup.py', 'setup.cfg', 'resource', 'asoc_ros', 'config',
                 'launch', 'urdf')


def wait_for(predicate, timeout=10.0, interval=0.01):
    """Poll ``predicate`` until it is truthy or ``timeout`` s pass; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(interval)


def udp_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every UDP socket the process holds (from `ss -uapn`)."""
    out = subprocess.run(['ss', '-uapnH'], capture_output=True, text=True).stdout
    found = []
    for line in out.splitlines():
        if f'pid={pid},' in line:
            address, port = line.split()[3].rsplit(':', 1)
            found.append((address.strip('[]'), int(port)))
    return found


def stray_processes() -> dict:
    """
    Return pid -> command line of every process this test session started that still runs.

    Found by the ASOC_TEST_SESSION they inherit, so orphans (re-parented to init) count too.
    """
    marker = f'ASOC_TEST_SESSION={os.environ["ASOC_TEST_SESSION"]}'.encode()
    found = {}
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            if marker not in (entry / 'environ').read_bytes().split(b'\0'):
                continue
            found[int(entry.name)] = (entry / 'cmdline').read_bytes().replace(b'\0', b' ').decode()
        except OSError:  # gone meanwhile, or not ours to read
            continue
    return found


def stale_shm_files(min_age: float = 10.0) -> list:
    """
    Return Fast DDS shared-memory files no live process holds (what `fastdds shm clean` removes).

    A process killed with -9 leaves its port behind; a participant that later gets the
    same port finds it "zombie", deletes and recreates it, and peers that still hold the
    old one write into nothing (eProsima/Fast-DDS#4728): a graph deaf for seconds.
    """
    held = set()
    for proc in Path('/proc').iterdir():
        if not proc.name.isdigit():
            continue
        try:
            held.update(re.findall(r'/dev/shm/(fastrtps_\S+)', (proc / 'maps').read_text()))
            for fd in (proc / 'fd').iterdir():
                target = os.readlink(fd)
                if target.startswith('/dev/shm/fastrtps_'):
                    held.add(target[len('/dev/shm/'):])
        except OSError:  # gone meanwhile, or not ours to read
            continue
    now = time.time()
    stale = []
    for path in Path('/dev/shm').glob('fastrtps_*'):
        base = path.name[:-3] if path.name.endswith('_el') else path.name
        try:
            young = now - path.stat().st_mtime < min_age
        except OSError:
            continue
        if not young and base not in held and base + '_el' not in held:
            stale.append(path)
    return stale


_MODULES = itertools.count()


@pytest.fixture(autouse=True, scope='module')
def graph_of_its_own():
    """
    Give every test module a ROS_DOMAIN_ID of its own, free of crashed processes' ports.

    Its processes inherit it.  A module that leaves a process running fails (and the
    process is killed): it would join the next module's graph and drive, or stop, a
    robot that is not its own.
    """
    run_domain = int(os.environ.setdefault('ASOC_RUN_DOMAIN', os.environ['ROS_DOMAIN_ID']))
    os.environ['ROS_DOMAIN_ID'] = str(1 + (run_domain - 1 + next(_MODULES)) % 230)
    for path in stale_shm_files():
        try:
            path.unlink()
        except OSError:
            pass
    yield
    wait_for(lambda: not stray_processes(), 10.0, interval=0.1)
    strays = stray_processes()
    for pid in strays:
        try:
            os.kill(pid, 9)
        except OSError:
            pass
    assert not strays, f'processes outlived their test module: {strays}'


@pytest.fixture(scope='session')
def colcon_ws(tmp_path_factory):
    """Return the package built by colcon from a copy of only what it ships."""
    if subprocess.run([sys.executable, '-m', 'colcon', '--help'],
                      capture_output=True).returncode != 0:
        pytest.fail('colcon is not installed: pip install colcon-common-extensions')
    ws = tmp_path_factory.mktemp('colcon_ws')
    src = ws / 'src' / 'asoc_ros'
    src.mkdir(parents=True)
    for name in PACKAGE_FILES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name,
                            ignore=shutil.ignore_patterns('__pycache__'))
        else:
            shutil.copy2(REPO / name, src / name)
    result = subprocess.run(
        [sys.executable, '-m', 'colcon', 'build', '--packages-select', 'asoc_ros'],
        cwd=ws, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return ws


def sourced_env(ws):
    """Return the environment `source install/setup.bash` gives, as a dict."""
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONPATH'}
    out = subprocess.run(['bash', '-c', f'source {ws}/install/setup.bash && env -0'],
                         env=env, capture_output=True, check=True).stdout
    return dict(item.split('=', 1) for item in out.decode().split('\0') if '=' in item)


@pytest.fixture
def ros_context():
    """Return a private rclpy Context (tier-2 tests): init, yield, shut down."""
    import rclpy
    from rclpy.context import Context
    context = Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


class TopicWatcher:
    """
    A test node keeping the latest message and a count per watched topic.

    :param context: The rclpy Context.
    :param topics: topic -> message type.
    :param name: Node name.
    """

    def __init__(self, context, topics, name='watcher'):
        import rclpy
        self.node = rclpy.create_node(name, context=context)
        self.lock = threading.Lock()
        self.last, self.count = {}, dict.fromkeys(topics, 0)
        for topic, kind in topics.items():
            self.node.create_subscription(kind, topic, self._keeper(topic), 50)

    def _keeper(self, topic):
        def keep(msg):
            with self.lock:
                self.last[topic] = msg
                self.count[topic] += 1
        return keep


class Spinner:
    """
    Spins each node in its own single-threaded executor thread; stop() joins them.

    One executor per node, as separate processes would have: a node flooded with
    messages (a probe subscribed to everything) cannot starve another's callbacks.
    rclpy's MultiThreadedExecutor is avoided: under load it starves timers.
    """

    def __init__(self, context, *nodes):
        from rclpy.executors import SingleThreadedExecutor
        self.nodes = nodes
        self.executors = []
        self.threads = []
        for node in nodes:
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(node)
            thread = threading.Thread(target=self._spin, args=(executor,), daemon=True)
            thread.start()
            self.executors.append(executor)
            self.threads.append(thread)

    @staticmethod
    def _spin(executor):
        try:
            executor.spin()
        except Exception:  # noqa: BLE001 - shutdown races end the spin
            pass

    def stop(self):
        for executor in self.executors:
            executor.shutdown(timeout_sec=2.0)
        for thread in self.threads:
            thread.join(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
