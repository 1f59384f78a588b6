"""The planned reference: limits held, optimal, and what it buys (tier 1: no rclpy)."""
from asoc_ros.params import build
from asoc_ros.path import FollowerConfig, PathFollower, square, tracking_errors, Trajectory
from asoc_ros.planning import (
    _plan_axis, AccelerationLimit, plan_reference, PlannedFollower, PlannerConfig
)
import numpy as np
import pytest

pytestmark = pytest.mark.unit


def _effect_by_recursion(steps, dt):
    """Return p_k's response to a unit a_j, built apart from the planner's effect_matrix."""
    effect = np.zeros((steps, steps))
    for j in range(steps):
        v = p = 0.0
        for k in range(steps):
            unit = 1.0 if k == j else 0.0
            p, v = p + v * dt + 0.5 * unit * dt * dt, v + unit * dt
            effect[k, j] = p
    return effect


@pytest.fixture(scope='module')
def planned():
    return square(), plan_reference(square(), 5.0, limit=AccelerationLimit.BOX)


def test_plan_respects_the_limit_starts_at_rest_and_integrates_exactly(planned):
    trajectory, plan = planned
    dt = plan.times[1] - plan.times[0]
    acc = np.diff(plan.velocity, axis=0) / dt
    assert np.abs(acc).max() <= 5.0 + 1e-6
    assert np.abs(acc).max() > 4.9  # the limit is what shapes the corners
    np.testing.assert_allclose(plan.velocity[0], 0.0)
    np.testing.assert_allclose(plan.position[0], trajectory.points[0])
    again = plan.position[:-1] + plan.velocity[:-1] * dt + 0.5 * acc * dt * dt
    np.testing.assert_allclose(plan.position[1:], again, atol=1e-9)


def test_plan_is_the_least_squares_optimum_under_the_box(planned):
    """KKT: zero gradient where the limit is slack, pushing outward where it binds."""
    trajectory, plan = planned
    dt = plan.times[1] - plan.times[0]
    ref, _ = trajectory.sample(plan.times)
    effect = _effect_by_recursion(len(ref) - 1, dt)
    for axis in (0, 1):
        a = _plan_axis(tuple(np.round(ref[:, axis] - ref[0, axis], 12)), dt, 5.0, 1e-3)
        gradient = effect.T @ (effect @ a - (ref[1:, axis] - ref[0, axis])) + 1e-3 * dt * a
        scale = np.abs(gradient).max()
        slack = np.abs(a) < 5.0 - 1e-3
        assert np.abs(gradient[slack]).max() < 1e-3 * scale
        bound = ~slack
        assert np.all(gradient[bound] * np.sign(a[bound]) <= 1e-3 * scale)


def test_a_higher_limit_lowers_the_floor_and_the_plan_moves_with_the_path():
    trajectory = square()
    floors = []
    for limit in (3.0, 5.0, 10.0):
        plan = plan_reference(trajectory, limit)
        scored = plan.times <= trajectory.duration
        floors.append(tracking_errors(plan.times[scored], plan.position[scored], trajectory,
                                      1.0).rms_pct_body)
    assert floors[0] > floors[1] > floors[2] > 0.5
    assert 3.0 < floors[1] < 5.0  # the floor in the 5 m/s^2 circle: about 3.9 % of the body
    plan = plan_reference(trajectory, 5.0)
    jumps = np.abs(np.diff(np.diff(plan.velocity, axis=0), axis=0)) / plan.times[1]
    assert (jumps > 5.0).sum() <= 2  # smoothing: no +A / -A chatter along the sides
    moved = plan_reference(square(origin=(10.0, -5.0)), 5.0)
    np.testing.assert_allclose(moved.position, plan_reference(trajectory, 5.0).position
                               + [10.0, -5.0], atol=1e-9)
    np.testing.assert_allclose(plan.shifted((10.0, -5.0)).position, moved.position, atol=1e-9)
    with pytest.raises(ValueError):
        plan_reference(trajectory, 0.0)


def test_planned_follower_feeds_the_plan_forward_and_back(planned):
    trajectory, plan = planned
    config = PlannerConfig(acceleration=5.0, lead_time=0.1, position_gain=6.0,
                           limit=AccelerationLimit.BOX)
    follower = PlannedFollower(trajectory, config)
    p, _ = plan.sample(2.0)
    _, v_ahead = plan.sample(2.1)
    v, omega = follower.command(2.0, np.array([p[0], p[1], 0.0]))
    np.testing.assert_allclose(v, v_ahead, atol=1e-12)  # on the plan: pure feed-forward
    v_off, _ = follower.command(2.0, np.array([p[0] - 0.1, p[1], 0.0]))
    np.testing.assert_allclose(v_off - v, [0.6, 0.0], atol=1e-12)
    assert omega == 0.0
    _, v_end = plan.sample(plan.times[-1] + 1.0)
    assert np.all(v_end == 0.0)


def test_both_followers_ask_a_robot_far_behind_for_its_top_speed_toward_the_path(planned):
    # A controller that got no joint states for its first second left the robot at the
    # start while the reference ran on: unheld, the feedback asked for 45 m/s, beyond the
    # controller's command_reject_above (20), and every command was refused to the end.
    trajectory, plan = planned
    config = PlannerConfig(acceleration=5.0, limit=AccelerationLimit.BOX)
    start = np.array([0.0, 0.0, 0.0])
    for follower in (PlannedFollower(trajectory, config, reference=plan),
                     PlannedFollower(trajectory, config, reference=plan, max_speed=2.0),
                     PathFollower(trajectory), PathFollower(trajectory, FollowerConfig(
                         max_speed=2.0))):
        top = getattr(follower, 'max_speed', None) or follower.config.max_speed
        p, _ = (plan.sample(4.0) if isinstance(follower, PlannedFollower)
                else trajectory.sample(4.0))
        v, _ = follower.command(4.0, start)
        assert np.hypot(*v) == pytest.approx(top, rel=1e-12)
        # Toward the reference (the feedback dominates 6 m away): within 15 degrees.
        assert np.dot(v, p[:2]) / (np.hypot(*v) * np.hypot(*p[:2])) > np.cos(np.radians(15))
        # Near the path, nothing is held: the command is feed-forward plus feedback.
        near, _ = follower.command(4.0, np.array([p[0] - 0.01, p[1], 0.0]))
        assert np.hypot(*near) < top


def test_max_speed_must_be_positive():
    with pytest.raises(ValueError, match='max_speed'):
        FollowerConfig(max_speed=0.0)


def _objective(plan, trajectory, smoothing=1e-3):
    """Return the planner's cost, from the plan's own positions and velocities."""
    dt = plan.times[1] - plan.times[0]
    ref, _ = trajectory.sample(plan.times)
    acc = np.diff(plan.velocity, axis=0) / dt
    return (np.sum((plan.position[1:] - ref[1:]) ** 2)
            + smoothing * dt * np.sum(acc ** 2)), acc


def test_disk_plan_keeps_the_friction_circle_and_lies_between_the_boxes():
    """Box(A / sqrt 2) is inside the disk, which is inside box(A): so are their optima."""
    trajectory = square()
    disk = plan_reference(trajectory, 6.9)
    cost, acc = _objective(disk, trajectory)
    norms = np.hypot(acc[:, 0], acc[:, 1])
    assert norms.max() <= 6.9 + 1e-6
    assert norms.max() > 6.85  # the start and the corners press on the circle
    np.testing.assert_allclose(disk.velocity[0], 0.0)
    dt = disk.times[1]
    again = disk.position[:-1] + disk.velocity[:-1] * dt + 0.5 * acc * dt * dt
    np.testing.assert_allclose(disk.position[1:], again, atol=1e-9)
    outer, _ = _objective(plan_reference(trajectory, 6.9, limit=AccelerationLimit.BOX),
                          trajectory)
    inner, _ = _objective(plan_reference(trajectory, 6.9 / np.sqrt(2),
                                         limit=AccelerationLimit.BOX), trajectory)
    assert outer < cost < inner


def test_disk_plan_is_optimal_and_on_one_axis_is_the_box_plan():
    """KKT on the disk: zero gradient inside, the gradient along -a on the circle."""
    trajectory = square()
    plan = plan_reference(trajectory, 6.9)
    dt = plan.times[1]
    ref, _ = trajectory.sample(plan.times)
    acc = np.diff(plan.velocity, axis=0) / dt
    err = plan.position[1:] - ref[1:]
    gradient = 2 * _effect_by_recursion(len(acc), dt).T @ err + 2e-3 * dt * acc
    scale = np.abs(gradient).max()
    norms = np.hypot(acc[:, 0], acc[:, 1])
    inside = norms < 6.9 - 1e-3
    assert np.abs(gradient[inside]).max() < 1e-4 * scale
    on = ~inside
    along = np.sum(gradient[on] * acc[on], axis=1) / norms[on]
    across = gradient[on, 0] * acc[on, 1] - gradient[on, 1] * acc[on, 0]
    assert np.all(along <= 1e-4 * scale)  # pushing outward, held by the circle
    assert np.abs(across / norms[on]).max() < 1e-4 * scale
    line = Trajectory([[0.0, 0.0], [4.5, 0.0]], 1.5)
    np.testing.assert_allclose(
        plan_reference(line, 6.9).position,
        plan_reference(line, 6.9, limit=AccelerationLimit.BOX).position, atol=1e-6)
    # A ROS value becomes the enum through the parameters' one mechanism, or is refused.
    assert build(PlannerConfig, {'limit': 'box'}).limit is AccelerationLimit.BOX
    with pytest.raises(ValueError, match='limit must be one of'):
        build(PlannerConfig, {'limit': 'circle'})


def test_disk_plan_has_the_same_bits_on_any_number_of_blas_threads():
    """One BLAS thread rounds a product unlike two (OpenBLAS); the plan must not differ."""
    from asoc_ros.planning import _plan_disk
    from threadpoolctl import threadpool_limits
    trajectory = square()
    times = np.arange(261) * 0.05
    ref, _ = trajectory.sample(times)
    rel = tuple(map(tuple, np.round(ref - ref[0], 12)))
    plans = []
    for threads in (1, 2):
        with threadpool_limits(limits=threads, user_api='blas'):
            plans.append(_plan_disk.__wrapped__(rel, 0.05, 6.9, 1e-3))
    np.testing.assert_array_equal(plans[0], plans[1])
