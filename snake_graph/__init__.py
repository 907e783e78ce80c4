"""
The process graph: start the nodes as processes, watch them, stop them.

Experiments and their reports.  It runs the real nodes, and the stand-ins of :mod:`snake_sim` where
a run is simulated.
"""
