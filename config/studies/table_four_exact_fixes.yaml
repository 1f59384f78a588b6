# Table IV explained, with the paper's absolute position updates as the paper gives them:
# without noise (the sim's fixes have 2 cm std by default).  table_four_seeds.yaml's
# rows with fixes, at sigma 4.5 cm with 20 seeds, the fixes exact: does knowing the
# terrain cut the error as the paper's 60.7 % once the fixes are exact?
#
#   ./run.sh run design --study config/studies/table_four_exact_fixes.yaml
#   python -m asoc_ros.design.knowledge out/design/table_four_exact_fixes.csv
name: table_four_exact_fixes
grid:
  suspension_travel: [0.1, 0.0]
  sigma_cm: [4.5]
  terrain: [true, false]
  absolute_position: [true]
  fix_noise: [0.0]
  imu_yaw: [false, true]
  planner_acceleration: [0.0]
seeds: 20
