"""
Stand-ins for the hardware.  Nothing in this package runs on a real robot.

- :mod:`snake_sim.plant` - the floor contact: the kinematic plant driven by the motors
- :mod:`snake_sim.boards` - the emulated motor boards (X-series servos on a pseudo-terminal)
- :mod:`snake_sim.cameras` - the rendered stereo cameras
- :mod:`snake_sim.sim_node` - all three as one node, ``snake_sim_node``
- :mod:`snake_sim.experiment` - closed-loop experiments on the simulated robot (config/experiments)
- :mod:`snake_sim.errors` - ``SimulationError``, the base of this package's errors
"""
