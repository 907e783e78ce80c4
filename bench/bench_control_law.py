"""
Control-law step (J, A, B, B+, analytic eta, u) and eta: analytic vs central finite differences.

Prints ``name: value unit`` lines.  Robots: the paper's 8-link robot for n = 8, and for n = 16, 32,
64 a robot with every second link wheeled (s = 0), which satisfies conditions 1-4 and (7).
"""
import os
import statistics
import sys
import time

# A control loop runs single-threaded: threaded BLAS only adds overhead on these small matrices
# (and contention on a 2-core machine).  Set before numpy loads.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_common.config import config_path  # noqa: E402
from snake_control.cost import cost_gradient, cost_gradient_finite_difference  # noqa: E402
from snake_control.law import control_input, ControlGains  # noqa: E402
from snake_control.robot import load_robot, RobotDescription  # noqa: E402


def robot_with(links):
    if links == 8:
        return load_robot(config_path('robots', 'eight_link.yaml'))
    return RobotDescription(links=links, half_link_length=0.0335,
                            wheeled_links=tuple(range(2, links + 1, 2)),
                            name=f'{links}_link').validate()


def median_seconds(function, budget=1.0, minimum_runs=20):
    """Median wall time of one call, over repeated batches filling about ``budget`` seconds."""
    function()
    start = time.perf_counter()
    function()
    single = max(time.perf_counter() - start, 1e-7)
    batch = max(1, int(0.01 / single))
    samples = []
    deadline = time.perf_counter() + budget
    while len(samples) < minimum_runs or time.perf_counter() < deadline:
        start = time.perf_counter()
        for _ in range(batch):
            function()
        samples.append((time.perf_counter() - start) / batch)
    return statistics.median(samples)


def main():
    rng = np.random.default_rng(0)
    for links in (8, 16, 32, 64):
        robot = robot_with(links)
        q = np.r_[0.01, -0.02, np.pi + 0.05, rng.uniform(-0.6, 0.6, links - 1)]
        w_desired = np.r_[0.0, 0.0, np.pi, np.zeros(robot.shape_index)]
        w_rate = np.r_[0.02, 0.0, 0.0, np.zeros(robot.shape_index)]
        gains = ControlGains(K=[3.0], alpha=0.005, a=5.0, b=1.0)
        step = median_seconds(lambda: control_input(robot, q, w_desired, w_rate, gains))
        analytic = median_seconds(lambda: cost_gradient(robot, q, 5.0, 1.0))
        numeric = median_seconds(lambda: cost_gradient_finite_difference(robot, q, 5.0, 1.0),
                                 budget=0.5, minimum_runs=5)
        print(f'control_law_step_n{links}: {step * 1e6:.1f} us', flush=True)
        print(f'eta_analytic_n{links}: {analytic * 1e6:.1f} us', flush=True)
        print(f'eta_finite_difference_n{links}: {numeric * 1e6:.1f} us', flush=True)
        print(f'eta_speedup_vs_finite_difference_n{links}: {numeric / analytic:.1f} x', flush=True)


if __name__ == '__main__':
    main()
