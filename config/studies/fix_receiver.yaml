# Which position fix receiver does the robot need?  The sim's 0.5 Hz fixes with each
# axis's std from exact (the paper's absolute position updates) through an RTK
# receiver's centimetre to a poor 5 cm, on sigma = 1.5 and 3 cm terrain; everything else
# is the ROS graph's default robot and follower on the paper's 4.5 m square at 1.5 m/s.
# (doc/design.md answers it from this study.)
#
#   ./run.sh run design --study config/studies/fix_receiver.yaml
name: fix_receiver
grid:
  fix_noise: [0.0, 0.005, 0.01, 0.02, 0.05]
  sigma_cm: [1.5, 3.0]
seeds: 5
