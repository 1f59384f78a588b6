"""Subscriptions that read their messages from bytes (``asoc_ros.nodes.views``, tier 2)."""

from conftest import Spinner, wait_for
import pytest

pytestmark = pytest.mark.node


class Logged:
    """Stands in for a node's logger: keeps what was logged at error."""

    def __init__(self):
        self.errors = []

    def error(self, text):
        self.errors.append(text)


def _joint_state(k):
    from sensor_msgs.msg import JointState
    return JointState(name=['a', 'b_joint'], position=[k, -1.5], velocity=[0.25, 3.0],
                      effort=[])


@pytest.fixture
def pair(ros_context):
    import rclpy
    a = rclpy.create_node('talker', context=ros_context)
    b = rclpy.create_node('listener', context=ros_context)
    spinner = []
    yield a, b, spinner
    for s in spinner:
        s.stop()  # destroys the nodes it spun
    if not spinner:
        a.destroy_node()
        b.destroy_node()


def _listen(node, msg_type, topic, **kwargs):
    from asoc_ros.nodes.views import subscribe
    got = []
    sub = subscribe(node, msg_type, topic, got.append, 10, **kwargs)
    return sub, got


def test_a_covered_type_arrives_as_a_view_with_every_field(pair):
    from asoc_ros.cdr import view_equals
    from sensor_msgs.msg import JointState
    talker, listener, spinner = pair
    sub, got = _listen(listener, JointState, 'joints')
    assert sub.raw
    pub = talker.create_publisher(JointState, 'joints', 10)
    spinner.append(Spinner(talker.context, talker, listener))
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    sent = [_joint_state(float(k)) for k in range(3)]
    for msg in sent:
        pub.publish(msg)
    assert wait_for(lambda: len(got) == 3, 10.0)
    assert all(not isinstance(v, JointState) and view_equals(v, m) for v, m in zip(got, sent))
    # What the replay as regression does: a message handed to the callback passes as is.
    sub.callback(sent[0])
    assert got[-1] is sent[0]


def test_unreadable_bytes_are_logged_and_dropped_and_the_next_message_arrives(pair):
    from sensor_msgs.msg import JointState
    talker, listener, spinner = pair
    logged = Logged()
    listener.get_logger = lambda: logged
    _, got = _listen(listener, JointState, 'joints')
    pub = talker.create_publisher(JointState, 'joints', 10)
    spinner.append(Spinner(talker.context, talker, listener))
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(b'\x00\x01\x00\x00\xff\xff')  # CDR's header, then a stamp cut short
    assert wait_for(lambda: logged.errors, 10.0)
    pub.publish(_joint_state(7.0))
    assert wait_for(lambda: got, 10.0)
    assert [v.position[0] for v in got] == [7.0]
    assert len(logged.errors) == 1 and 'unreadable sensor_msgs/msg/JointState' in \
        logged.errors[0]


def test_bytes_the_reader_refuses_are_deserialised_by_rclpy(pair, monkeypatch):
    from asoc_ros import cdr
    from sensor_msgs.msg import JointState

    def refuse(*_args, **_kwargs):
        raise cdr.CdrError('as a big-endian sender would be')
    monkeypatch.setattr(cdr, 'decode', refuse)
    talker, listener, spinner = pair
    _, got = _listen(listener, JointState, 'joints')
    pub = talker.create_publisher(JointState, 'joints', 10)
    spinner.append(Spinner(talker.context, talker, listener))
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(_joint_state(2.0))
    assert wait_for(lambda: got, 10.0)
    assert isinstance(got[0], JointState) and got[0] == _joint_state(2.0)


def test_off_and_uncovered_types_take_rclpy_messages(pair, monkeypatch):
    from asoc_ros.nodes import views
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from sensor_msgs.msg import JointState
    _, listener, _ = pair
    sub, _ = _listen(listener, PoseWithCovarianceStamped, 'fix')
    assert not sub.raw
    monkeypatch.setattr(views, 'ENABLED', False)
    sub, _ = _listen(listener, JointState, 'joints')
    assert not sub.raw


def test_the_journal_passes_the_message_info_with_the_view(pair):
    from asoc_ros.nodes.journal import InputJournal
    from sensor_msgs.msg import JointState
    talker, listener, spinner = pair
    journal = InputJournal(listener, enabled=True)
    got = []
    sub = journal.subscribe(JointState, 'joints', got.append, 10, trigger=True)
    assert sub.raw
    pub = talker.create_publisher(JointState, 'joints', 10)
    spinner.append(Spinner(talker.context, talker, listener))
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    pub.publish(_joint_state(1.0))
    assert wait_for(lambda: got, 10.0)
    assert got[0].position[0] == 1.0 and journal._seq[0] >= 1


def test_a_published_view_reaches_an_rclpy_subscriber_as_the_message(pair):
    from asoc_ros.cdr import View, view_equals
    from asoc_ros.nodes import views
    from nav_msgs.msg import Odometry
    talker, listener, spinner = pair
    got = []
    listener.create_subscription(Odometry, 'odom', got.append, 10)  # rclpy's own
    pub = talker.create_publisher(Odometry, 'odom', 10)
    spinner.append(Spinner(talker.context, talker, listener))
    assert wait_for(lambda: pub.get_subscription_count() == 1, 10.0)
    msg = views.message(Odometry)
    assert type(msg) is View
    expected = Odometry()
    for m in (msg, expected):
        m.header.frame_id, m.child_frame_id = 'odom', 'base_link'
        m.pose.pose.position.x, m.twist.twist.angular.z = 1.25, -0.5
        m.pose.covariance[7] = m.twist.covariance[35] = 0.01
    views.publish(pub, msg)
    views.publish(pub, expected)  # rclpy's message goes as it is
    assert wait_for(lambda: len(got) == 2, 10.0)
    assert view_equals(got[0], expected) and view_equals(got[1], expected)


def test_off_or_uncovered_a_node_fills_rclpy_messages(monkeypatch):
    from asoc_ros.nodes import views
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from nav_msgs.msg import Odometry
    assert type(views.message(PoseWithCovarianceStamped)) is PoseWithCovarianceStamped
    monkeypatch.setattr(views, 'ENABLED', False)
    assert type(views.message(Odometry)) is Odometry


def test_the_sims_bytes_are_its_typed_messages(ros_context, monkeypatch):
    # Two sims, one publishing bytes and one rclpy's messages: each step's outbox, read
    # back, is the same message field by field (the noise draws alike from one seed).
    from asoc_ros.cdr import view_equals
    from asoc_ros.nodes import views
    from asoc_ros.nodes.sim import SimNode
    from rclpy.parameter import Parameter
    from rclpy.serialization import deserialize_message
    sims = []
    for label, enabled in (('bytes', True), ('typed', False)):
        monkeypatch.setattr(views, 'ENABLED', enabled)
        sims.append(SimNode(context=ros_context, namespace=label, parameter_overrides=[
            Parameter('lockstep', value=True), Parameter('terrain.sigma', value=0.03),
            Parameter('fix_rate', value=50.0)]))
    try:
        for step in range(5):
            boxes = [sim._messages(sim.world) for sim in sims]
            assert [p.topic_name for p, _ in boxes[0]] == [p.topic_name for p, _ in boxes[1]]
            for (pub, data), (_, msg) in zip(*boxes):
                if type(data) is bytes:
                    data = deserialize_message(data, pub.msg_type)
                assert view_equals(data, msg), pub.topic_name
            assert sum(type(d) is bytes for _, d in boxes[0]) >= 9
            for sim in sims:
                sim.world.step()
    finally:
        for sim in sims:
            sim.destroy_node()
