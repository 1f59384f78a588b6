"""
Tier 2: the lean executor runs every kind of callback rclpy's does, and keeps up with change.

It keeps its wait set between wakes and calls callbacks directly, so each test here is
about what that could get wrong: entities created or destroyed while it spins (from its
own thread and from another), message-info callbacks, services and clients, coroutine
callbacks and tasks, ``spin_until_future_complete``, shutdown, and nodes with waitables
(handed to rclpy's implementation).  The graph tests (lockstep determinism, bringup) run
on it as well: bringup and every ``ros2 run`` node use it.
"""
import threading

from conftest import wait_for
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Int32
from std_srvs.srv import Trigger

pytestmark = pytest.mark.node

RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def rclpy_way(monkeypatch):
    """Count the wakes handed to rclpy's own implementation (there should be none)."""
    from rclpy.executors import SingleThreadedExecutor
    calls = []
    original = SingleThreadedExecutor._spin_once_impl
    monkeypatch.setattr(SingleThreadedExecutor, '_spin_once_impl',
                        lambda *args, **kw: (calls.append(1), original(*args, **kw))[1])
    return calls


@pytest.fixture
def spun(ros_context, rclpy_way):
    """Return (executor, node_a, node_b) with the executor spinning in a thread."""
    import rclpy
    from asoc_ros.nodes.lean_executor import LeanExecutor
    executor = LeanExecutor(context=ros_context)
    a = rclpy.create_node('lean_a', context=ros_context)
    b = rclpy.create_node('lean_b', context=ros_context)
    for node in (a, b):
        executor.add_node(node)
    errors = []

    def spin():
        try:
            executor.spin()
        except BaseException as exc:  # a dead executor must fail the test, not pass it
            errors.append(exc)
            raise
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    yield executor, a, b
    assert thread.is_alive() and errors == [], f'spin died: {errors}'
    executor.shutdown(timeout_sec=2.0)
    thread.join(timeout=5.0)
    assert not thread.is_alive(), 'spin did not return after shutdown'
    a.destroy_node()
    b.destroy_node()
    assert rclpy_way == []  # every wake was the lean executor's own


def test_subscriptions_timers_and_message_info_callbacks_run(spun):
    executor, a, b = spun
    got, infos, ticks = [], [], []
    b.create_subscription(Int32, 'numbers', lambda m: got.append(m.data), RELIABLE)
    b.create_subscription(Int32, 'numbers', lambda m, info: infos.append(info), RELIABLE)
    a.create_timer(0.01, lambda: ticks.append(1))
    pub = a.create_publisher(Int32, 'numbers', RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() == 2, 10.0)
    for i in range(20):
        pub.publish(Int32(data=i))
    assert wait_for(lambda: len(got) == 20 and len(infos) == 20, 10.0)
    assert got == list(range(20))  # in order, none twice
    assert all(info['source_timestamp'] > 0 for info in infos)
    assert wait_for(lambda: len(ticks) >= 5, 10.0)


def test_an_entity_destroyed_while_it_spins_is_not_called_again_and_a_new_one_is(spun):
    executor, a, b = spun
    old, new = [], []
    pub = a.create_publisher(Int32, 'numbers', RELIABLE)
    sub = b.create_subscription(Int32, 'numbers', lambda m: old.append(m.data), RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(Int32(data=1))
    assert wait_for(lambda: old == [1], 10.0)
    # Destroyed from this thread while the executor waits on it in its own.
    assert b.destroy_subscription(sub)
    b.create_subscription(Int32, 'numbers', lambda m: new.append(m.data), RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(Int32(data=2))
    assert wait_for(lambda: new == [2], 10.0)
    assert old == [1]
    # A timer that cancels itself from its own callback is not called again.
    fired = []
    timer = a.create_timer(0.005, lambda: (fired.append(1), timer.cancel()))
    assert wait_for(lambda: fired, 10.0)
    pub.publish(Int32(data=3))  # a few more wakes
    assert wait_for(lambda: new == [2, 3], 10.0)
    assert fired == [1]


def test_an_entity_a_callback_destroys_is_not_called_after_it(spun):
    """Held from wake to wake, a destroyed one's handle lives on until the executor lets go."""
    executor, a, b = spun
    gate, inside, got, killed = threading.Event(), threading.Event(), [], []
    a.create_subscription(Int32, 'gate', lambda m: (inside.set(), gate.wait(10.0)), RELIABLE)

    def kill(msg):
        b.destroy_subscription(victim)  # it has a QoS event handler (a waitable) too
        killed.append(msg.data)
    b.create_subscription(Int32, 'kill', kill, RELIABLE)  # before the victim in every wake
    victim = b.create_subscription(Int32, 'numbers', lambda m: got.append(m.data), RELIABLE)
    pubs = {topic: a.create_publisher(Int32, topic, RELIABLE)
            for topic in ('gate', 'kill', 'numbers')}
    assert wait_for(lambda: all(p.get_subscription_count() == 1 for p in pubs.values()), 10.0)
    pubs['numbers'].publish(Int32(data=1))
    assert wait_for(lambda: got == [1], 10.0)  # a wake with nothing new: handles held
    pubs['gate'].publish(Int32(data=0))
    assert inside.wait(10.0)  # the executor is in a callback: the next two wait for it
    pubs['kill'].publish(Int32(data=7))
    pubs['numbers'].publish(Int32(data=2))  # ready in the same wake, after the kill
    gate.set()
    assert wait_for(lambda: killed == [7], 10.0)
    assert wait_for(lambda: pubs['numbers'].get_subscription_count() == 0, 10.0)
    pubs['kill'].publish(Int32(data=8))  # and it spins on
    assert wait_for(lambda: killed == [7, 8], 10.0)
    assert got == [1]


def test_services_clients_coroutines_and_tasks(spun):
    executor, a, b = spun
    a.create_service(Trigger, 'plain', lambda req, resp: _answer(resp, 'plain'))

    async def slow(req, resp):
        return _answer(resp, 'async')
    a.create_service(Trigger, 'async', slow)
    for name, expected in (('plain', 'plain'), ('async', 'async')):
        client = b.create_client(Trigger, name)
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        assert wait_for(future.done, 10.0), name
        assert future.result().message == expected

    async def twice(x):
        return 2 * x
    task = executor.create_task(twice, 21)
    assert wait_for(task.done, 10.0)
    assert task.result() == 42

    seen = []

    async def on_message(msg):
        seen.append(msg.data)
    b.create_subscription(Int32, 'numbers', on_message, RELIABLE)
    pub = a.create_publisher(Int32, 'numbers', RELIABLE)
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(Int32(data=7))
    assert wait_for(lambda: seen == [7], 10.0)


def _answer(response, message):
    response.success, response.message = True, message
    return response


def test_spin_until_future_complete_and_a_qos_event_handler(ros_context, rclpy_way):
    import rclpy
    from asoc_ros.nodes.lean_executor import LeanExecutor
    from rclpy.event_handler import SubscriptionEventCallbacks
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    executor = LeanExecutor(context=ros_context)
    node = rclpy.create_node('lean_c', context=ros_context)
    executor.add_node(node)
    incompatible = rclpy.task.Future()
    # A reliable subscription and a best-effort publisher never match: the subscription's
    # QoS event handler (a waitable) reports it.
    node.create_subscription(
        Int32, 'numbers', lambda m: None, RELIABLE, event_callbacks=SubscriptionEventCallbacks(
            incompatible_qos=lambda event: incompatible.set_result(event.total_count)))
    node.create_publisher(Int32, 'numbers', QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        executor.spin_until_future_complete(incompatible, timeout_sec=10.0)
        assert incompatible.done() and incompatible.result() >= 1
        assert rclpy_way == []  # the lean executor's own wakes ran the handler
    finally:
        executor.shutdown(timeout_sec=2.0)
        node.destroy_node()


def test_a_task_waiting_on_a_future_does_not_keep_the_executor_awake(spun, monkeypatch):
    import time
    import rclpy
    from asoc_ros.nodes import lean_executor
    executor, a, b = spun
    never = rclpy.task.Future()

    async def waits():
        await never
    task = executor.create_task(waits)
    assert wait_for(lambda: executor._tasks and executor._tasks[0][0] is task, 10.0)
    spins = []  # every spin_once runs the tasks first
    run_tasks = lean_executor.LeanExecutor._run_tasks
    monkeypatch.setattr(executor, '_run_tasks', lambda: (spins.append(1), run_tasks(executor)))
    time.sleep(0.5)  # nothing to do: the executor should sit in its wait
    assert not task.done()
    assert len(spins) < 20, f'{len(spins)} wakes in 0.5 s with nothing to do'
    never.set_result(None)
    executor.wake()  # a future without an executor wakes nobody by itself
    assert wait_for(task.done, 10.0)


def test_parameter_services_are_answered_but_left_out_of_most_waits(spun, monkeypatch):
    import time
    from asoc_ros.nodes import lean_executor, wait_entities
    from rcl_interfaces.srv import GetParameters
    executor, a, b = spun
    fills = []  # whether each wait set held rclpy's own services
    fill = wait_entities.Entities.fill
    monkeypatch.setattr(wait_entities.Entities, 'fill',
                        lambda self, polled=True: (fills.append(polled), fill(self, polled)))
    a.declare_parameter('answer', 42)
    client = b.create_client(GetParameters, '/lean_a/get_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    # Idle, the executor waits on them too, and answers at once.
    future = client.call_async(GetParameters.Request(names=['answer']))
    assert wait_for(future.done, 10.0)
    assert future.result().values[0].integer_value == 42
    # Busy (a timer every 2 ms), most wakes leave them out, and they are still answered.
    a.create_timer(0.002, lambda: None)
    fills.clear()
    start = time.monotonic()
    assert wait_for(lambda: len(fills) >= 100, 20.0)
    calls = [client.call_async(GetParameters.Request(names=['answer'])) for _ in range(3)]
    assert wait_for(lambda: all(c.done() for c in calls), 10.0)
    assert [c.result().values[0].integer_value for c in calls] == [42, 42, 42]
    polled, elapsed = sum(fills), time.monotonic() - start
    # At most one wait on them per SERVICE_POLL, plus the one a wake after it refills.
    assert polled <= elapsed / lean_executor.SERVICE_POLL + 2, (polled, len(fills), elapsed)
    assert len(fills) - polled >= 50


def test_only_rclpy_s_own_services_are_left_out(spun):
    from asoc_ros.nodes import wait_entities
    from rcl_interfaces.srv import SetParameters
    executor, a, b = spun
    # The node's own server of a parameter service type (a parameter proxy) is not rclpy's.
    proxy = a.create_service(SetParameters, 'proxy/set_parameters',
                             lambda request, response: response)
    entities = wait_entities.Entities(executor)
    polled = {h.pointer for h in entities.polled}
    waited = {h.pointer for h in entities.handles['service']}
    assert proxy.handle.pointer in waited and proxy.handle.pointer not in polled
    # Seven a node: six parameter services and the type description.
    names = sorted(s.srv_name for n in (a, b) for s in n.services
                   if s.handle.pointer in polled)
    assert len(names) == 14, names
    assert sum(name.endswith('/get_type_description') for name in names) == 2, names
    assert sum(name.endswith('/set_parameters') for name in names) == 2, names
