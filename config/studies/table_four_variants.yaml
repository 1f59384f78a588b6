# Table IV, explained (issue 11, item 4): which model assumption, if any, gives the
# paper's effect of terrain knowledge (-60.7 % RMS with 0.5 Hz fixes, -75.3 % without)?
# Table IV's four cells (fixes yes/no x terrain knowledge yes/no) at every Table III
# sigma, with the paper's follower, for the default robot (module suspension, 0.1 m
# travel) and rigid modules (suspension_travel 0), with the paper's wheel-only dead
# reckoning (imu_yaw false) and with the IMU's yaw rate.  Wheels are spheres already:
# the paper's thin-wheel contact (doc/sim.md).  No tuning toward the paper.
#
#   ./run.sh run design --study config/studies/table_four_variants.yaml
name: table_four_variants
grid:
  suspension_travel: [0.1, 0.0]
  sigma_cm: [0.0, 1.5, 3.0, 4.5]
  terrain: [true, false]
  absolute_position: [true, false]
  imu_yaw: [false, true]
  planner_acceleration: [0.0]
seeds: 5
