"""
A publish that blocks never stops the sim's physics or its brake (tier 2).

Fast DDS's shared-memory transport, which rmw_fastrtps always adds on one host, blocks a
writer for its port health check (1 s, sometimes several in a row) when a subscriber's
process died with its port full: measured, kill -9 of a controller stalled the sim's
``/clock`` publish for 3.0 s.  Hardware does not stop when a reader dies, so the sim's
physics and its command timeout must not either.
"""
import threading
import time

from conftest import Spinner, wait_for
import numpy as np
import pytest
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.node


def test_physics_and_the_brake_go_on_while_a_publish_blocks(ros_context, capfd):
    from asoc_ros.nodes.sim import SimNode
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('real_time_factor', value=1.0)])
    spinner = Spinner(ros_context, node)
    release = threading.Event()
    blocked = threading.Event()
    joints = node.out.joints
    real_publish = joints.publish

    def stuck(msg):  # what a dead subscriber's full port does to the writer
        blocked.set()
        release.wait(10.0)
        real_publish(msg)

    try:
        assert wait_for(lambda: node.world.time > 0.1, 10.0)
        node._on_command(Float64MultiArray(data=[3.0] * 8))
        t_command = node.world.time
        assert wait_for(lambda: np.all(node.world.setpoints == 3.0), 5.0)
        joints.publish = stuck
        assert blocked.wait(5.0)
        t_blocked, wall_blocked = node.world.time, time.monotonic()
        # command_timeout is 0.5 s: the brake comes with the physics, the publish is stuck.
        assert wait_for(lambda: np.all(node.world.setpoints == 0.0), 3.0), (
            f'physics stalled at t = {node.world.time:.3f} s behind the blocked publish')
        assert node.world.time - t_command >= 0.5
        assert time.monotonic() - wall_blocked < 2.0
        assert node.command_timeouts == 1
        assert wait_for(lambda: node.world.time - t_blocked > 1.5, 5.0)
        sent = node.outbox.published
        joints.publish = real_publish
        release.set()
        # Publishing resumes with the newest step, not a backlog of stale ones.
        assert wait_for(lambda: node.outbox.published > sent + 10, 5.0)
        assert node.outbox.dropped > 0
        assert wait_for(lambda: 'a publish blocked for' in capfd.readouterr().err, 5.0)
    finally:
        release.set()
        spinner.stop()
