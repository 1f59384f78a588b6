# Defaults of the controller node (ros2_controllers' names where they exist).
# Generated from asoc_ros/node_parameters.py by `python -m asoc_ros.node_parameters --write`; edit the dataclasses, not this.
controller:
  ros__parameters:
    update_rate: 100.0  # wheel command rate with trigger timer (otherwise the first update's dt), Hz
    trigger: 'timer'  # 'timer' (update_rate), 'joint_states' (one command per joint state, lowest latency, on sensor time) or 'cmd_vel' (one command per velocity command, on the last joint state's stamp; a joint state alone sends zeros once the velocity command is older than cmd_vel_timeout): the lockstep chain
    publish_input_journal: false  # publish ~/input_journal (which input messages each computation took and the clocks it read), for replay as regression
    cmd_vel_timeout: 0.5  # a command expires this long after it arrived (steady and ROS clock), s
    joint_state_timeout: 0.2  # no joint_states this long: the watchdog sends zero wheel commands, s
    terrain_timeout: 0.5  # terrain_inclination age after which flat terrain is assumed, s
    odom_timeout: 0.5  # odom age after which inertial commands are refused, s
    stamp_tolerance: 0.5  # a message stamped further than this in the future or past of the node clock is refused, s
    time_jump_threshold: 1.0  # a forward ROS clock step larger than this (or any backward step) clears every input, s
    watchdog_rate: 10.0  # rate of the zero commands sent while joint_states are missing (steady clock), Hz
    use_stamped_vel: false  # cmd_vel is TwistStamped
    command_reject_above: 20.0  # a command component larger than this (m/s or rad/s) is absurd: rejected, wheels to zero
    # wheel_joints: [...]  # order of the 2N values in a wheel command (empty: asoc_1_wheel_1, asoc_1_wheel_2, asoc_2_wheel_1, ...)
    linear:
      x:
        max_velocity: 3.0  # velocity limit
        max_acceleration: 6.9  # acceleration limit
      y:
        max_velocity: 3.0  # velocity limit
        max_acceleration: 6.9  # acceleration limit
    angular:
      z:
        max_velocity: 3.0  # velocity limit
        max_acceleration: 6.0  # acceleration limit
    max_wheel_speed: 40.0  # wheel speed saturation, rad/s
    terrain_compensation: true  # eq 9 with terrain angles (false: flat eq 8)
