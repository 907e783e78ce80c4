"""
Tuning from a bag: closed-loop re-simulation speed and a sweep of 12 sets on the cores.

Prints ``name: value unit`` lines.  The 30 s run is the demo's (experiment case 2 from its initial
state, the simulated robot's servo lag and camera rate), re-simulated as ``snake bag rerun
--closed-loop`` re-simulates a bag of it; ``--bag BAG`` times a recorded bag instead.  The sweep
is alpha in [0, 0.001, 0.005, 0.01] x K in [1, 2, 3] of that run, on ``--jobs`` processes
(default 2), and on one for the speed-up.
"""
import argparse
import os
import sys
import tempfile
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_tune.resimulate import resimulate  # noqa: E402
from snake_tune.scenario import scenario_from_bag, scenario_from_experiment  # noqa: E402
from snake_tune.sweep import load_sweep, run_sweep  # noqa: E402
import yaml  # noqa: E402


def best_of(count, function):
    times = []
    for _ in range(count):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--bag', default=None)
    parser.add_argument('--jobs', type=int, default=2)
    args = parser.parse_args()
    scenario = (scenario_from_bag(args.bag) if args.bag else scenario_from_experiment('case2'))
    name = 'bag' if args.bag else 'case2'
    elapsed = best_of(3, lambda: resimulate(scenario))
    print(f'resim_{name}_simulated: {scenario.duration:.1f} s', flush=True)
    print(f'resim_{name}_wall_time: {elapsed:.2f} s', flush=True)
    print(f'resim_{name}_speed: {scenario.duration / elapsed:.1f} x real time', flush=True)
    with tempfile.TemporaryDirectory() as folder:
        source = {'bag': os.path.abspath(args.bag)} if args.bag else {'experiment': 'case2'}
        path = os.path.join(folder, 'sweep.yaml')
        with open(path, 'w', encoding='utf-8') as stream:
            yaml.safe_dump({'sweep': dict(source, grid={'alpha': [0.0, 0.001, 0.005, 0.01],
                                                        'K': [1.0, 2.0, 3.0]})}, stream)
        sweep = load_sweep(path)
        walls = {}
        for jobs in sorted({1, args.jobs}, reverse=True):
            start = time.perf_counter()
            run_sweep(sweep, os.path.join(folder, f'out_{jobs}'), jobs=jobs)
            walls[jobs] = time.perf_counter() - start
    count = len(sweep.sets)
    print(f'sweep_{count}_sets_{args.jobs}_jobs_wall_time: {walls[args.jobs]:.1f} s', flush=True)
    print(f'sweep_{count}_sets_1_job_wall_time: {walls[1]:.1f} s', flush=True)
    print(f'sweep_{count}_sets_speedup_{args.jobs}_jobs: {walls[1] / walls[args.jobs]:.2f} x',
          flush=True)
    print(f'sweep_{count}_sets_{args.jobs}_jobs_speed: '
          f'{count * scenario.duration / walls[args.jobs]:.1f} x real time', flush=True)


if __name__ == '__main__':
    main()
