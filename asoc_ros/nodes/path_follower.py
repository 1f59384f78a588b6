"""
``ros2 run asoc_ros path_follower``: the paper's square (or YAML waypoints) at speed.

Feed-forward of the path velocity plus proportional feedback on ``odom``, published as an
inertial-frame velocity on ``cmd_vel_inertial`` (the controller's Fig. 8 input) at ``rate``
or, with ``trigger: odom``, once per odom (the lockstep chain); the path goes out once on
``plan`` (nav_msgs/Path, latched, in the odom pose's frame).  The path starts once
something subscribes to ``cmd_vel_inertial``, ``start_delay`` after the first odom at the
soonest, and holds still before.  At the end it stops, logs the RMS tracking error
(against ``/ground_truth/odom`` when that topic exists, and against ``odom``) and
optionally writes the trace to ``report_file`` (JSON).
"""

from __future__ import annotations

import json
from typing import Optional

from asoc_ros.node_parameters import FollowerTrigger, PathFollowerParameters
from asoc_ros.nodes import views
from asoc_ros.nodes.main import run_node
from asoc_ros.nodes.messages import LATCHED, time_of, yaw_from_quaternion
from asoc_ros.nodes.parameters import declare_parameters, declare_robot
from asoc_ros.nodes.views import subscribe
from asoc_ros.path import PathFollower, square, tracking_errors, Trajectory
from asoc_ros.planning import plan_reference, PlannedFollower
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy


class PathFollowerNode(Node):
    """The path follower.  Keyword arguments go to ``rclpy.node.Node``."""

    def __init__(self, **kwargs) -> None:
        super().__init__('path_follower', **kwargs)
        self.robot = declare_robot(self)
        params = declare_parameters(self, PathFollowerParameters)
        self.side, self.speed, self.waypoints = params.side, params.speed, params.waypoints
        self.start_delay, self.report_file = params.start_delay, params.report_file
        self.follower_config = params.follower
        rate, gt_topic = params.rate, params.ground_truth_topic
        if len(self.waypoints) > 1 and (len(self.waypoints) % 2 or len(self.waypoints) < 4):
            raise ValueError('waypoints must hold x, y pairs, at least two points')
        self.follower: Optional[PathFollower] = None
        self._pose: Optional[np.ndarray] = None
        self._truth: Optional[np.ndarray] = None
        self._truth_stamp: Optional[float] = None
        self._first_odom: Optional[float] = None
        self._waiting_said = False
        self._t0: Optional[float] = None
        self._frame = 'map'
        self._on_odom_stamp = params.trigger is FollowerTrigger.ODOM
        self._stamp: Optional[float] = None  # of the last odom (trigger odom: the clock)
        # t: path time of each command's odom pose; t_true: of each ground-truth sample
        # (every one of the path, not one per tick).
        self.trace: dict[str, list] = {'t': [], 'estimated': [], 'true': [], 't_true': []}
        self.finished = False
        self.result: Optional[dict] = None
        self._shape_plan = None  # the plan depends only on the path's shape: solve it now
        if params.planner.acceleration > 0.0:
            # Before any subscription: a node others can see takes their messages at once
            # (solving takes 0.1-0.5 s; meanwhile the odom would queue and be dropped).
            self._shape_plan = plan_reference(self._trajectory(0.0, 0.0),
                                              params.planner.acceleration, params.planner.dt,
                                              limit=params.planner.limit)
        any_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        subscribe(self, Odometry, 'odom', self._on_odom, any_qos)
        if gt_topic:
            subscribe(self, Odometry, gt_topic, self._on_truth, any_qos)
        self.pub = self.create_publisher(Twist, 'cmd_vel_inertial', 10)
        self._cmd = views.message(Twist)
        self.pub_plan = self.create_publisher(Path, 'plan', LATCHED)
        if not self._on_odom_stamp:
            self.create_timer(1.0 / rate, self._tick)

    def _now(self) -> float:
        if self._on_odom_stamp:  # one command per odom, timed by its stamps
            return self._stamp
        return self.get_clock().now().nanoseconds * 1e-9

    @staticmethod
    def _pose_of(msg: Odometry) -> np.ndarray:
        p = msg.pose.pose
        return np.array([p.position.x, p.position.y, yaw_from_quaternion(p.orientation)])

    def _on_odom(self, msg: Odometry) -> None:
        self._frame = msg.header.frame_id
        pose = self._pose_of(msg)
        if not np.all(np.isfinite(pose)):
            return
        self._pose = pose
        self._stamp = time_of(msg.header.stamp)
        if self._first_odom is None:
            self._first_odom = self._now()
        if self._on_odom_stamp:
            self._tick()

    def _on_truth(self, msg: Odometry) -> None:
        self._truth = self._pose_of(msg)
        self._truth_stamp = time_of(msg.header.stamp)
        self._keep_truth()

    def _keep_truth(self) -> None:
        # Every ground-truth sample of the path once, at its own stamp, as it arrives: the
        # score does not depend on how the executor orders it against the ticks (with
        # trigger odom at real time the first tick came before the first truth).
        if self.follower is None or self.finished or self._truth is None:
            return
        t = self._truth_stamp - self._t0
        if t < 0.0 or (self.trace['t_true'] and t <= self.trace['t_true'][-1]):
            return
        self.trace['t_true'].append(t)
        self.trace['true'].append(self._truth[:2].tolist())

    def _trajectory(self, x0: float, y0: float) -> Trajectory:
        if len(self.waypoints) > 1:
            pts = np.asarray(self.waypoints, dtype=float).reshape(-1, 2) + [x0, y0]
            return Trajectory(pts, self.speed)
        return square(self.side, self.speed, origin=(x0, y0))

    def _listened_to(self) -> bool:
        # The path's clock starts only once a controller takes the commands: started before,
        # the reference runs ahead of a robot that cannot follow it yet.  In a process of
        # its own the follower's subscriber once matched 0.94 s after its first odom
        # (2026-12-24, the launch layout).
        if self.pub.get_subscription_count() > 0:
            return True
        if not self._waiting_said:
            self._waiting_said = True
            self.get_logger().info(f'waiting for a subscriber on {self.pub.topic_name} '
                                   '(the controller) before starting the path')
        return False

    def _start(self, now: float) -> None:
        params = self.params
        x0, y0 = self._pose[:2] if params.origin_at_start else (params.origin_x, params.origin_y)
        trajectory = self._trajectory(x0, y0)
        planner = params.planner
        if planner.acceleration > 0.0:
            # Solved in __init__ and moved here: a callback that blocked for the solve would
            # see a stale sim clock when it returned (the executor updates it).
            self.follower = PlannedFollower(trajectory, planner, self.follower_config.yaw_gain,
                                            self._shape_plan.shifted((x0, y0)),
                                            self.follower_config.max_speed)
        else:
            self.follower = PathFollower(trajectory, self.follower_config)
        # Path time counts from the pose the path starts at (a timer tick sees the odom of
        # the step before it; with trigger odom the two are the same).
        self._t0 = self._stamp
        self._keep_truth()  # one stamped at the start may have come before it
        self.pub_plan.publish(self._plan(trajectory))
        self.get_logger().info(f'following a {trajectory.length:.1f} m path at '
                               f'{self.speed} m/s ({trajectory.duration:.1f} s), reference '
                               + (f'planned with |a| <= {planner.acceleration} m/s^2'
                                  if planner.acceleration > 0.0 else 'as the paper'))

    def _plan(self, trajectory: Trajectory) -> Path:
        # Nav2's plan message: the waypoints in the odom pose's frame (map, REP-105).
        plan = Path()
        plan.header.stamp = self.get_clock().now().to_msg()
        plan.header.frame_id = self._frame
        for x, y in trajectory.points:
            pose = PoseStamped()
            pose.header = plan.header
            pose.pose.position.x, pose.pose.position.y = float(x), float(y)
            pose.pose.orientation.w = 1.0
            plan.poses.append(pose)
        return plan

    def _tick(self) -> None:
        if self._pose is None:
            return
        if self.finished:
            if self._on_odom_stamp:
                self.pub.publish(Twist())  # the chain goes on: hold still
            return
        now = self._now()
        if self.follower is None:
            if now - self._first_odom < self.start_delay or not self._listened_to():
                if self._on_odom_stamp:
                    self.pub.publish(Twist())
                return
            self._start(now)
        traj = self.follower.trajectory
        if now - self._t0 > traj.duration + 1.0:
            self.pub.publish(Twist())
            self._finish()
            return
        # Path time from the pose's stamp, not from when the tick happens to run: with the
        # odom a steady step behind the tick the commands are the same either way, but
        # they no longer depend on how the executor orders the tick against the odom.
        t = self._stamp - self._t0
        v, omega = self.follower.command(t, self._pose)
        cmd = self._cmd  # refilled each time: publish() serialises it before it returns
        cmd.linear.x, cmd.linear.y, cmd.angular.z = float(v[0]), float(v[1]), float(omega)
        views.publish(self.pub, cmd)
        self.trace['t'].append(t)
        self.trace['estimated'].append(self._pose[:2].tolist())

    def _finish(self) -> None:
        traj = self.follower.trajectory
        t = np.array(self.trace['t'])
        result = {'path_length_m': traj.length, 'speed_mps': self.speed, 'start_s': self._t0,
                  'odom': tracking_errors(t, np.array(self.trace['estimated']), traj,
                                          self.robot.body_length).as_dict()}
        if self.trace['true']:
            # Scored at the truth's own stamps: against the desired point of the tick, a
            # truth one step old added 3.7 % to the RMS of a headless trial (6.84 -> 7.09).
            result['ground_truth'] = tracking_errors(np.array(self.trace['t_true']),
                                                     np.array(self.trace['true']), traj,
                                                     self.robot.body_length).as_dict()
            result['ground_truth_samples'] = len(self.trace['true'])
        self.result = result
        scored = result.get('ground_truth', result['odom'])
        self.get_logger().info(
            f'path done: RMS tracking error {scored["rms_pct_body"]:.2f} % of body length '
            f'(contour {scored["contour_rms_pct_body"]:.2f} %), against '
            f'{"ground truth" if "ground_truth" in result else "odom"}')
        if self.report_file:
            desired, _ = traj.sample(t)
            with open(self.report_file, 'w', encoding='utf-8') as out:
                json.dump({**result, 'trace': {**self.trace, 'desired': desired.tolist()}}, out)
        self.finished = True  # last: whoever waits on it may read the report now


def main(args=None) -> int:
    """Entry point of ``ros2 run asoc_ros path_follower``."""
    return run_node(PathFollowerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
