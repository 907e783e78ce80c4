"""
Rates for graph tests that assert how well the loop tracks, and why not the demo's.

The demo's rates (1 kHz physics, 60 Hz cameras, 200 Hz bus cycle) are what ``bench/`` measures
(``bench/bench_graph_budget.py``, docs/budget.md).  Measured 2026-12-25 on this 2-core machine,
alone, with the images recorded: the graph takes 1.59 of its 2 cores, the poses come at 99.8 %
of 60 Hz and the joint states at 95.5 % (worst 94 %) of 200 Hz with 0.36 % of the bus reads
lost; in a slower state of the machine that day 93 % (worst 85 %).  A test asserts bounds that
need the loop to keep up with its own rates whatever else the CI machine runs, with a margin of
three times the benchmark's worst run; at the demo's rates there is no such margin yet, so every
graph test stays at half rates (30 Hz cameras, 500 Hz physics, a 100 Hz bus cycle: the loop
keeps up with room to spare):

- test_graph.py: tracking under 10 mm (the benchmark's worst 0.6 mm: margin enough) but also
  more than half the nominal pose and joint-state rates, against a worst of 85 % of 200 Hz for
  the joint states: a margin of 1.7x, not 3x;
- test_graph_cli.py, test_supervision_graph.py, test_graph_stop_signals.py: a respawn's return
  within its bound, which DDS matching on loaded cores already stretches at half rates
  (docs/supervision.md);
- test_namespaces.py: two robots, twice the load: both cores are busy even at half rates;
- test_hosts.py: three network namespaces with the images over UDP: at the demo's rates 20 of
  60 poses a second arrive (docs/budget.md, section 6);
- test/snake_view/test_page_live.py: the graph plus the viewer and a browser.
"""

#: process name -> parameters, as ``ExperimentGraph(node_overrides=...)`` takes them
LIGHTER_RATES = {'sim': {'camera_rate': 30.0, 'physics_rate': 500.0},
                 'driver': {'cycle_rate': 100.0}}
#: joint states a second at LIGHTER_RATES (one per bus cycle)
JOINT_STATE_RATE_HZ = LIGHTER_RATES['driver']['cycle_rate']
#: head poses a second at LIGHTER_RATES (at most one per stereo pair)
HEAD_POSE_RATE_HZ = LIGHTER_RATES['sim']['camera_rate']
