# A sweep of snake tune (the format: snake_tune/sweep.py): the null-space gain alpha against the
# feedback gain K, each set a closed-loop re-simulation of experiment case 2 (30 s from its initial
# state, the simulated robot's servo lag).  To tune on a recorded run instead, replace
# "experiment: case2" by "bag: <run folder>/bag" and add "servo_lag: auto" and
# "camera_delay: auto" (the effects measured in the bag).
#   snake tune config/sweeps/case2_alpha_k.yaml
sweep:
  experiment: case2
  grid:
    alpha: [0.0, 0.001, 0.005, 0.01]
    K: [1.0, 2.0, 3.0]
  select:
    minimize: tracking_rms_position_mm
    require:
      manipulability_a_min: {min: 5.0}   # stay far from the singular configurations
