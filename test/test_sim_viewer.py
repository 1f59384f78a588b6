"""
Tier 2: the sim node's ``viewer`` where a display exists.

This machine has none, so MuJoCo's passive viewer is replaced by a stand-in that records
what the node asks of it: a real window is not tested here (``viewer`` without a display
is, in test_sim_node.py).
"""
from conftest import wait_for
import pytest
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

pytestmark = pytest.mark.node


class FakeViewer:
    """What ``mujoco.viewer.launch_passive`` returns, minus the window."""

    def __init__(self, model, data) -> None:
        self.model, self.data = model, data
        self.syncs = 0
        self.closed = False

    def is_running(self) -> bool:
        return not self.closed

    def sync(self) -> None:
        self.syncs += 1

    def close(self) -> None:
        self.closed = True


def test_the_viewer_shows_the_sims_model_follows_it_and_closes_with_it(ros_context,
                                                                       monkeypatch):
    import mujoco.viewer
    from asoc_ros.nodes.sim import SimNode
    opened = []

    def launch_passive(model, data):
        opened.append(FakeViewer(model, data))
        return opened[-1]

    monkeypatch.setattr(mujoco.viewer, 'launch_passive', launch_passive)
    monkeypatch.setenv('DISPLAY', ':0')
    node = SimNode(context=ros_context, parameter_overrides=[
        Parameter('viewer', value=True), Parameter('real_time_factor', value=0.0)])
    try:
        [first] = opened
        assert first.model is node.world.model and first.data is node.world.data
        assert wait_for(lambda: first.syncs > 10, 10.0)  # the picture follows each step
        # A reset onto other terrain builds a new model: its window closes and a new one
        # shows the new model (the service's callback, called as the executor would).
        node.set_parameters([Parameter('terrain.seed', value=7),
                             Parameter('terrain.sigma', value=0.02)])
        response = node._on_reset(Trigger.Request(), Trigger.Response())
        assert response.success, response.message
        assert first.closed and len(opened) == 2
        assert opened[1].model is node.world.model and opened[1].model is not first.model
        assert wait_for(lambda: opened[1].syncs > 10, 10.0)
    finally:
        node.destroy_node()
    assert opened[-1].closed  # destroying the node closes its window
