"""
Rates for graph tests that assert how well the loop tracks, and why not the demo's.

The demo's rates (1 kHz physics, 60 Hz cameras, 200 Hz bus cycle) keep a 2-core machine busy:
measured with ``top`` on a quiet machine, the simulator takes 0.89 of a core, vision 0.35,
driver 0.33, controller 0.29 and the observer 0.08, and vision then uses 34-45 of the 60 frames
a second.  A loop that runs out of processor is a speed figure, for ``bench/`` (the closed-loop
benchmark runs the demo's rates); a test that asserts tracking needs the loop to keep up with
its own rates, whatever else the CI machine runs.  At half those rates (30 Hz is a common camera
rate, a 100 Hz bus cycle is still faster than the 100 Hz control tick needs) the loop keeps up
with room to spare.
"""

#: process name -> parameters, as ``ExperimentGraph(node_overrides=...)`` takes them
LIGHTER_RATES = {'sim': {'camera_rate': 30.0, 'physics_rate': 500.0},
                 'driver': {'cycle_rate': 100.0}}
#: joint states a second at LIGHTER_RATES (one per bus cycle)
JOINT_STATE_RATE_HZ = LIGHTER_RATES['driver']['cycle_rate']
#: head poses a second at LIGHTER_RATES (at most one per stereo pair)
HEAD_POSE_RATE_HZ = LIGHTER_RATES['sim']['camera_rate']
