"""
Offline case 2 (30 s simulated): speed against real time, and accuracy against a 1 ms RK4 run.

Prints ``name: value unit`` lines.  The reference run (RK4, 1 ms step) takes about half a minute.
"""
import os
import sys
import time

# Single-threaded BLAS, as the control loop runs (see bench_control_law.py).
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_control.scenario import load_scenario  # noqa: E402
from snake_control.simulation import simulate_scenario  # noqa: E402


def main():
    scenario = load_scenario('case2')
    timings = []
    for _ in range(3):
        start = time.perf_counter()
        result = simulate_scenario(scenario)
        timings.append(time.perf_counter() - start)
    elapsed = min(timings)
    print(f'offline_case2_step: {scenario.integrator_step * 1e3:.0f} ms', flush=True)
    print(f'offline_case2_wall_time: {elapsed:.2f} s', flush=True)
    print(f'offline_case2_speed: {scenario.duration / elapsed:.1f} x real time', flush=True)
    print('computing the 1 ms RK4 reference ...', file=sys.stderr, flush=True)
    reference = simulate_scenario(scenario, step=0.001)
    head_error = np.linalg.norm(result.q[:, :2] - reference.q[:, :2], axis=1).max()
    angle_error = np.abs(result.q[:, 2:] - reference.q[:, 2:]).max()
    print(f'offline_case2_head_error_vs_rk4_1ms: {head_error:.2e} m', flush=True)
    print(f'offline_case2_angle_error_vs_rk4_1ms: {angle_error:.2e} rad', flush=True)


if __name__ == '__main__':
    main()
