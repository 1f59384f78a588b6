# Table IV explained, at the paper's sigma with 20 seeds: the 5 seeds of
# table_four_variants.yaml do not resolve the wheel-only cells at sigma 4.5 cm (the
# per-seed cuts spread by 11-70 points, and a change that moved every trial by an ulp
# in its first steps moved their means by up to 40 points).  The same grid at 4.5 cm only.
#
#   ./run.sh run design --study config/studies/table_four_seeds.yaml
name: table_four_seeds
grid:
  suspension_travel: [0.1, 0.0]
  sigma_cm: [4.5]
  terrain: [true, false]
  absolute_position: [true, false]
  imu_yaw: [false, true]
  planner_acceleration: [0.0]
seeds: 20
