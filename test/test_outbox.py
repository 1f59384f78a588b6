"""The sim's publishing thread without ROS (tier 1): order, dropping, waiting, errors."""
import threading

from asoc_ros.nodes.outbox import Outbox
from conftest import wait_for
import pytest

pytestmark = pytest.mark.unit


class FakePublisher:
    """Record what is published; block while ``gate`` is clear."""

    def __init__(self):
        self.sent = []
        self.gate = threading.Event()
        self.gate.set()
        self.waiting = threading.Event()

    def publish(self, msg):
        if not self.gate.is_set():
            self.waiting.set()
            self.gate.wait(10.0)
        self.sent.append(msg)


def test_batches_go_out_in_order_and_in_order_within_a_batch():
    pub = FakePublisher()
    box = Outbox()
    try:
        for k in range(50):
            box.put([(pub, (k, 'a')), (pub, (k, 'b'))], wait=True)
        assert wait_for(lambda: len(pub.sent) == 100, 5.0)
        assert pub.sent == [(k, c) for k in range(50) for c in 'ab']
        assert box.dropped == 0 and box.published == 50
    finally:
        box.close()


def test_a_blocked_publish_keeps_the_newest_batches_and_reports_the_stall():
    pub = FakePublisher()
    stalls = []
    box = Outbox(depth=3, on_stall=lambda s, d: stalls.append((s, d)), stall_after=0.05)
    try:
        pub.gate.clear()
        box.put([(pub, 0)])
        assert pub.waiting.wait(5.0)  # batch 0 is stuck in publish
        for k in range(1, 11):
            box.put([(pub, k)])  # never blocks
        assert box.dropped == 7
        threading.Event().wait(0.1)  # the stall's length, not a synchronisation
        pub.gate.set()
        assert wait_for(lambda: len(pub.sent) == 4, 5.0)
        assert pub.sent == [0, 8, 9, 10]  # the stuck one, then the newest three
        assert len(stalls) == 1 and stalls[0][0] >= 0.05 and stalls[0][1] == 7
    finally:
        pub.gate.set()
        box.close()


def test_put_with_wait_waits_for_room_instead_of_dropping():
    pub = FakePublisher()
    box = Outbox(depth=2)
    try:
        pub.gate.clear()
        box.put([(pub, 0)], wait=True)
        assert pub.waiting.wait(5.0)
        box.put([(pub, 1)], wait=True)
        box.put([(pub, 2)], wait=True)
        done = threading.Event()
        threading.Thread(target=lambda: (box.put([(pub, 3)], wait=True), done.set())).start()
        assert not done.wait(0.2)  # full: the fourth waits
        pub.gate.set()
        assert done.wait(5.0)
        assert wait_for(lambda: len(pub.sent) == 4, 5.0)
        assert pub.sent == [0, 1, 2, 3] and box.dropped == 0
    finally:
        pub.gate.set()
        box.close()


def test_an_error_is_reported_and_ends_the_thread_only_when_asked():
    class Broken:

        def publish(self, msg):
            raise RuntimeError(f'failed {msg}')

    errors = []
    box = Outbox(on_error=lambda exc: errors.append(str(exc)) or len(errors) < 2)
    box.put([(Broken(), 1)])
    assert wait_for(lambda: errors == ['failed 1'], 5.0)
    assert box.alive  # on_error said go on
    box.put([(Broken(), 2)])
    assert wait_for(lambda: not box.alive, 5.0)  # on_error said stop (the context is gone)
    assert errors == ['failed 1', 'failed 2']
    with pytest.raises(ValueError):
        Outbox(depth=0)
