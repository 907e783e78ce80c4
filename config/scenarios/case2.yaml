# Paper section VI.A, case 2 (Fig. 6): 7-link robot, the redundancy used (alpha = 0.005, a = 5, b = 1).
# x_d = +0.02 t (head-first, docs/conventions.md, section 3).
scenario:
  name: case2
  description: "case 2: 7-link, alpha = 0.005, a = 5, b = 1 (redundancy used)"
  robot: seven_link
  initial:
    w: [-0.01, -0.01, pi - 0.05]                              # x_h, y_h, theta_h
    theta: [pi/90, pi/120, pi/110, pi/100, pi/80, pi/70]      # phi_1 .. phi_6
  trajectory:
    - {type: linear, initial: 0.0, rate: 0.02}
    - {type: constant, value: 0.0}
    - {type: constant, value: pi}
  gains: {K: [3, 3, 3], alpha: 0.005, a: 5, b: 1}
  duration: 30.0
  sample_period: 0.1
  integrator: {method: rk4, step: 0.02}             # head within 1e-9 m of a 1 ms RK4 run
