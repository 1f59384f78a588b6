# The one robot description every asoc_ros node and tool reads (paper §VI defaults).
# It is an ordinary ROS 2 parameter file: the `/**` wildcard gives every node the
# `robot.*` parameters, so `--ros-args --params-file config/robot.yaml` works for any
# node, and asoc_ros.robot_description.load_robot_description() reads the same file.
/**:
  ros__parameters:
    robot:
      num_modules: 4          # N ASOC modules, at zeta_n = 2*pi*(n-1)/N
      body_length: 1.0        # m, longest side of the body (isotropy normalisation)
      body_radius: 0.5        # m, r: body centre to each module's alpha axis
      h: 0.10                 # m, alpha-joint base to the axle plane (Table I, d_2)
      l_offset: 0.10          # m, alpha axis to axle midpoint
      l_split: 0.20           # m, distance between the two wheels of a module
      wheel_radius: 0.10      # m, R
      wheel_width: 0.04       # m, tyre width (simulation only)
      mass: 22.0              # kg, total robot mass
      wheel_mass: 0.4         # kg, each wheel
      axle_mass: 0.3          # kg, each axle (below the axle force sensor, with its wheels)
      link_mass: 0.3          # kg, each offset link and suspension carriage
      suspension_stiffness: 1000.0   # N/m, vertical travel of each module
      suspension_damping: 60.0      # N s/m
      suspension_travel: 0.10        # m, half range; 0.0 makes the modules rigid
      max_wheel_speed: 40.0          # rad/s, the drive's limit (motor drivers saturate here)
