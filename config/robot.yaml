# The one robot description every asoc_ros node and tool reads (paper §VI).
# An ordinary ROS 2 parameter file: `/**` gives every node the `robot.*`
# parameters, so `--params-file config/robot.yaml` works for any node.
# Generated from asoc_ros/node_parameters.py by `python -m asoc_ros.node_parameters --write`; edit the dataclasses, not this.
/**:
  ros__parameters:
    robot:
      num_modules: 4  # number of ASOC modules N, at zeta_n = 2 pi (n-1)/N
      body_length: 1.0  # longest side of the body, m (isotropy normalisation)
      body_radius: 0.5  # r: body centre to each alpha axis, m
      h: 0.1  # alpha-joint base to the axle plane, m (Table I, d_2)
      l_offset: 0.1  # alpha axis to axle midpoint, m
      l_split: 0.2  # distance between the two wheels of a module, m
      wheel_radius: 0.1  # R, m
      wheel_width: 0.04  # tyre width, m (simulation only)
      mass: 22.0  # total robot mass, kg
      wheel_mass: 0.4  # mass of one wheel, kg
      axle_mass: 0.3  # mass of one axle (below the axle force sensor, with its wheels), kg
      link_mass: 0.3  # mass of one offset link and suspension carriage, kg
      suspension_stiffness: 1000.0  # module suspension spring rate, N/m
      suspension_damping: 60.0  # module suspension damping, N s/m
      suspension_travel: 0.1  # module suspension half range, m (0 = rigid)
      beta_limit_deg: 60.0  # axle roll (beta) joint range, +- degrees
      max_wheel_speed: 40.0  # the drive's wheel speed limit, rad/s (motor drivers saturate here)
