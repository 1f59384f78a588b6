"""
``ros2 run asoc_ros render BAG -o run.mp4``: a recorded run as a video of the robot.

Everything comes from the bag: the terrain from the sim's latched ``/terrain_marker``,
the true body pose from ``/ground_truth/odom``, the joints from ``/joint_states`` and the
desired path from the follower's ``plan``.  Each frame poses the MuJoCo model (no
physics) and draws it offscreen (:mod:`asoc_ros.sim.scene`, EGL unless ``MUJOCO_GL``
says otherwise), the desired path in blue and the path driven so far in red.  Writes an
MP4 (imageio-ffmpeg) and, with ``--frames DIR``, every frame as a PNG; ``--still PNG``
writes one frame (``--at`` seconds into the run) instead.  ``render --trial --sigma-cm
4.5 --seed 1 -o trial.mp4`` draws a headless closed-loop trial (no DDS, no bag) instead.
"""

from __future__ import annotations

import argparse
import bisect
import dataclasses
from pathlib import Path
import sys
import time
from typing import Optional, Sequence

from asoc_ros.bag.format import BagError, import_message
from asoc_ros.bag.reader import read_messages
from asoc_ros.robot_description import load_robot_description
from asoc_ros.sim.scene import Scene, terrain_from_triangles, use_offscreen_gl
import numpy as np
from rclpy.serialization import deserialize_message

TOPICS = ('/terrain_marker', '/ground_truth/odom', '/joint_states', '/plan')


@dataclasses.dataclass
class Run:
    """What a bag says about a run, in stamp order (seconds)."""

    terrain_points: np.ndarray
    pose_times: list[float]
    poses: list[tuple[np.ndarray, np.ndarray]]   # world position, w-x-y-z
    joint_times: list[float]
    joints: list[dict[str, float]]
    plan: Optional[np.ndarray]

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, dict[str, float]]:
        """Return the latest pose and joints stamped at or before ``t``."""
        i = max(0, bisect.bisect_right(self.pose_times, t) - 1)
        j = max(0, bisect.bisect_right(self.joint_times, t) - 1)
        return (*self.poses[i], self.joints[j] if self.joints else {})


def _stamp(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def read_run(bag: Path) -> Run:
    """
    Return the run a bag holds.

    :raises BagError: when the bag lacks the terrain marker or the ground truth.
    """
    terrain, plan = None, None
    pose_times, poses, joint_times, joints = [], [], [], []
    for m in read_messages(bag):
        if m.topic not in TOPICS:
            continue
        msg = deserialize_message(m.data, import_message(m.type_name))
        if m.topic == '/terrain_marker':
            terrain = np.array([[p.x, p.y, p.z] for p in msg.points])
        elif m.topic == '/ground_truth/odom':
            p = msg.pose.pose
            pose_times.append(_stamp(msg.header))
            poses.append((np.array([p.position.x, p.position.y, p.position.z]),
                          np.array([p.orientation.w, p.orientation.x, p.orientation.y,
                                    p.orientation.z])))
        elif m.topic == '/joint_states':
            joint_times.append(_stamp(msg.header))
            joints.append(dict(zip(msg.name, msg.position)))
        else:
            plan = np.array([[s.pose.position.x, s.pose.position.y] for s in msg.poses])
    if terrain is None or not poses:
        raise BagError(f'{bag}: no /terrain_marker or /ground_truth/odom: not a recorded '
                       'sim run (bringup --record)')
    order = np.argsort(pose_times, kind='stable')
    jorder = np.argsort(joint_times, kind='stable')
    return Run(terrain, [pose_times[i] for i in order], [poses[i] for i in order],
               [joint_times[i] for i in jorder], [joints[i] for i in jorder], plan)


def bag_frames(run: Run, scene: Scene, terrain, times: np.ndarray):
    """Yield a frame of the recorded run at each of ``times`` (stamps, s)."""
    desired = None if run.plan is None else np.vstack([run.plan, run.plan[:1]])
    trail = np.array([p[0][:2] for p in run.poses])
    for t in times:
        position, quaternion, joints = run.at(float(t))
        scene.pose(position, quaternion, joints)
        driven = trail[:bisect.bisect_right(run.pose_times, float(t))]
        yield scene.render(terrain, desired, driven)


def trial_frames(config, robot, fps: float, width: int, height: int):
    """
    Run a headless trial (:func:`asoc_ros.closed_loop.run_trial`); return its frames.

    :return: ``(scene, frame times, frame iterator)``; the trial has run by then.
    """
    from asoc_ros.closed_loop import run_trial
    states: list[tuple[float, np.ndarray]] = []
    terrain = []

    def grab(world, t):
        if not terrain:
            terrain.append(world.terrain)
        if not states or t - states[-1][0] >= 1.0 / fps - 1e-9:
            states.append((t, world.data.qpos.copy()))
    result = run_trial(config, robot, on_step=grab)
    scene = Scene(robot, terrain[0], width, height)
    desired = np.vstack([result.desired_xy[::10], result.desired_xy[-1:]])

    def frames(times):
        for t, qpos in states:
            if t < times[0] - 1e-9 or t > times[-1] + 1e-9:
                continue
            scene.set_qpos(qpos)
            driven = result.true_xy[:bisect.bisect_right(result.times, t)]
            yield scene.render(terrain[0], desired, driven)
    return scene, np.array([t for t, _ in states]), frames


def _parse(argv):
    parser = argparse.ArgumentParser(prog='render', description=__doc__.strip().split('\n')[0])
    parser.add_argument('bag', type=Path, nargs='?', help='a recorded run (bringup --record)')
    parser.add_argument('--trial', action='store_true',
                        help='render a headless trial of the square instead of a bag')
    parser.add_argument('--sigma-cm', type=float, default=3.0, help='--trial terrain, cm')
    parser.add_argument('--seed', type=int, default=1, help='--trial terrain seed')
    parser.add_argument('-o', '--output', type=Path, help='MP4 to write')
    parser.add_argument('--frames', type=Path, help='also write every frame as PNG here')
    parser.add_argument('--still', type=Path, help='write one frame as PNG instead')
    parser.add_argument('--at', type=float, default=5.0, help='time of --still in the run, s')
    parser.add_argument('--fps', type=float, default=20.0)
    parser.add_argument('--width', type=int, default=640)
    parser.add_argument('--height', type=int, default=480)
    parser.add_argument('--max-frames', type=int, default=None)
    parser.add_argument('--robot', type=Path, default=None, help='robot description YAML')
    args = parser.parse_args(argv)
    if not (args.output or args.still or args.frames):
        parser.error('say where to write: -o run.mp4, --frames DIR or --still PNG')
    if (args.bag is None) == (not args.trial):
        parser.error('give a bag or --trial (one of them)')
    if args.fps <= 0 or args.width < 16 or args.height < 16:
        parser.error('--fps must be > 0 and the image at least 16 x 16')
    return args


def _write(args, times: np.ndarray, make_frames) -> int:
    import imageio.v2 as imageio
    if args.still:
        args.still.parent.mkdir(parents=True, exist_ok=True)
        at = times[min(len(times) - 1, int(np.searchsorted(times, times[0] + args.at)))]
        imageio.imwrite(args.still, next(iter(make_frames(np.array([at])))))
        return 0
    if args.max_frames is not None:
        times = times[:args.max_frames]
    writer = None
    if args.output:
        args.output.parent.mkdir(parents=True, exist_ok=True)
        writer = imageio.get_writer(args.output, fps=args.fps, codec='libx264',
                                    macro_block_size=8, quality=7)
    if args.frames:
        args.frames.mkdir(parents=True, exist_ok=True)
    count, t0 = 0, time.perf_counter()
    for frame in make_frames(times):
        if writer is not None:
            writer.append_data(frame)
        if args.frames:
            imageio.imwrite(args.frames / f'frame_{count:05d}.png', frame)
        count += 1
    if writer is not None:
        writer.close()
    elapsed = time.perf_counter() - t0
    print(f'render: {count} frames in {elapsed:.1f} s ({count / elapsed:.1f} frames/s)'
          f'{f" -> {args.output}" if args.output else ""}')
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of ``ros2 run asoc_ros render``."""
    args = _parse(argv)
    use_offscreen_gl()  # before anything imports mujoco: the backend is chosen at import
    try:
        robot = load_robot_description(args.robot)
        if args.trial:
            from asoc_ros.closed_loop import TrialConfig
            scene, times, make_frames = trial_frames(
                TrialConfig(sigma_cm=args.sigma_cm, seed=args.seed), robot, args.fps,
                args.width, args.height)
        else:
            run = read_run(args.bag)
            terrain = terrain_from_triangles(run.terrain_points)
            scene = Scene(robot, terrain, args.width, args.height)
            times = np.arange(run.pose_times[0], run.pose_times[-1] + 1e-9, 1.0 / args.fps)

            def make_frames(at):
                return bag_frames(run, scene, terrain, at)
    except (BagError, OSError, ValueError) as exc:
        print(f'render: {exc}', file=sys.stderr)
        return 1
    try:
        return _write(args, times, make_frames)
    finally:
        scene.close()


if __name__ == '__main__':
    sys.exit(main())
