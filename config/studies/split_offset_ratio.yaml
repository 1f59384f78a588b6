# Which l_split / l_offset tracks best on rough terrain, for 3, 4 and 6 modules?
# (doc/design.md answers it from this study.)  l_offset stays at config/robot.yaml's
# 0.10 m, so the ratio sets l_split = ratio * 0.10 m; everything else is the ROS graph's
# default robot and follower on the paper's 4.5 m square at 1.5 m/s.
#
#   ./run.sh run design --study config/studies/split_offset_ratio.yaml
name: split_offset_ratio
grid:
  l_split_over_l_offset: [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
  num_modules: [3, 4, 6]
  sigma_cm: [0.0, 4.5]
seeds: 3
