# controller_node parameters: experiment case 2 of the paper (section VII.A), 7-link robot.
#   controller_node --ros-args --params-file config/controller.yaml
# Floating-point parameters must be written as floats (3.0, not 3).
/**:
  ros__parameters:
    robot: seven_link                # a name in config/robots, or a path to a robot YAML
                                     # (was robot_description: still read, with a warning)
    control_rate: 100.0              # [Hz]
    K: [2.0, 2.0, 2.0]               # [1/s] for x_h, y_h, theta_h (then passive joints)
    alpha: 0.005                     # null-space gain; 0 = redundancy unused (case 1)
    a: 5.0                           # weight of det(A^T A) in V
    b: 1.0                           # weight of det(B B^T) in V
    trajectory: "[{type: constant, value: 0.5}, {type: linear, initial: 1.0, rate: -0.01}, {type: constant, value: pi/2}]"
    input_timeout: 0.1               # [s] inputs older than this -> zero command
    max_joint_velocity: 3.0          # [rad/s] whole-vector scaling above this
    singular_threshold: 0.05         # manipulability of A below this: singular fallback
    singular_velocity_limit: 0.5     # [rad/s] whole-vector limit in the singular fallback
    autostart: false                 # true: t = 0 at start; false: wait for ~/activate
    tick_on_pose: true               # also compute a command as soon as a new head pose arrives
