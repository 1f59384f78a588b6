# The same question with the wheel spacing fixed: l_split stays at config/robot.yaml's
# 0.20 m and the ratio sets l_offset = 0.20 m / ratio.  Beside split_offset_ratio.yaml
# (l_offset fixed, wheels moving apart as the ratio grows) it tells the ratio's effect
# from the wider axle's (doc/design.md).
name: split_offset_ratio_fixed_split
ratio_holds: l_split
grid:
  l_split_over_l_offset: [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0]
  num_modules: [3, 4, 6]
  sigma_cm: [4.5]
seeds: 3
