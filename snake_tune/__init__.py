"""
Tuning from a bag: closed-loop what-if re-simulation and parameter sweeps.

``snake bag rerun --closed-loop`` (:mod:`snake_tune.rerun`) re-simulates a recorded run with the
controller's own core driving the kinematic plant; ``snake tune SWEEP.yaml``
(:mod:`snake_tune.sweep`) runs many parameter sets of one bag or one experiment in parallel.
"""
