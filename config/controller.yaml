# Defaults of the controller node (ros2_controllers' parameter names where they exist).
controller:
  ros__parameters:
    update_rate: 100.0
    trigger: timer
    publish_input_journal: false
    cmd_vel_timeout: 0.5
    use_stamped_vel: false
    terrain_compensation: true
    command_reject_above: 20.0
    joint_state_timeout: 0.2
    terrain_timeout: 0.5
    odom_timeout: 0.5
    max_wheel_speed: 40.0
    linear:
      x:
        max_velocity: 3.0
        max_acceleration: 5.0
      y:
        max_velocity: 3.0
        max_acceleration: 5.0
    angular:
      z:
        max_velocity: 3.0
        max_acceleration: 6.0
