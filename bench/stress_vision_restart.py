"""
Kill -9 the vision process of the running graph and restart it, many times (experiment case 2).

Not part of `make bench`: a run of 200 restarts takes about 15 minutes.

    .venv/bin/python bench/stress_vision_restart.py [--restarts 200] [--per-graph 8]

Each graph gets a new random ROS_DOMAIN_ID and runs `--per-graph` cycles, so that the head stays
in the cameras' view.  A cycle (the waits are the random kill and restart times, not
synchronization):
1. wait 0-2 s;
2. SIGKILL the vision node;
3. wait 0-2 s;
4. start the vision node again;
5. wait up to 15 s for 5 new head poses.

When a restart gets no pose, the script stops and says which kind of failure it was:
- `no_image`: the simulator still runs (its true pose keeps coming), but the vision node gets no
  image. This is the stale shared-memory port, see snake_graph/dds_profile.py.
- `simulator_stalled`: the simulator itself stopped.
- `other`.

It also prints each process's mapped Fast DDS ports, with `(deleted)` for segments that were
unlinked.  Prints `name: value unit` lines at the end.
"""
import argparse
import os
import random
import shutil
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from snake_graph.errors import GraphError  # noqa: E402
from snake_graph.graph import ExperimentGraph  # noqa: E402
from snake_sim.experiment import load_experiment  # noqa: E402


def mapped_ports(pid):
    """
    Fast DDS port segments mapped by process ``pid`` (Linux /proc), e.g.

    ``fastrtps_port24419 (deleted)``.
    """
    try:
        with open(f'/proc/{pid}/maps', encoding='utf-8') as maps:
            return sorted({line.split(None, 5)[-1].strip().rsplit('/', 1)[-1]
                           for line in maps if 'fastrtps_port' in line})
    except OSError:
        return []


def classify(observer, window=3.0):
    """
    Return which failure it is.

    The simulator is stalled when no true pose (60 Hz) arrives within ``window`` seconds;
    otherwise the vision node's diagnostics tell.
    """
    true_poses = observer.count('sim_true_head_pose')
    deadline = time.monotonic() + window
    while observer.count('sim_true_head_pose') == true_poses:
        if time.monotonic() > deadline:
            return 'simulator_stalled'
        time.sleep(0.02)
    if 'no image for' in observer.describe():
        return 'no_image'
    return 'other'


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--restarts', type=int, default=200)
    parser.add_argument('--per-graph', type=int, default=8)
    args = parser.parse_args(argv)
    done, failure = 0, None
    started = time.monotonic()
    while done < args.restarts and failure is None:
        run_dir = tempfile.mkdtemp(prefix='stress_vision_restart_')
        graph = ExperimentGraph(load_experiment('case2'), run_dir, record=False,
                                domain_id=random.randint(1, 101))
        with graph:
            graph.start()
            graph.activate(True)
            observer = graph.observer
            for _ in range(min(args.per_graph, args.restarts - done)):
                time.sleep(random.uniform(0.0, 2.0))
                graph.stop_process('vision', kill=True)
                time.sleep(random.uniform(0.0, 2.0))
                poses = observer.count('head_pose')
                graph.start_process('vision')
                done += 1
                try:
                    graph.wait_for(lambda: observer.count('head_pose') > poses + 5, 15.0,
                                   'poses after the restart')
                except GraphError as error:
                    failure = classify(observer)
                    print(f'restart {done} failed ({failure}): {error}; run folder {run_dir}')
                    for name, process in graph.processes.items():
                        print(f'  {name} maps {" ".join(mapped_ports(process.pid))}')
                    break
                print(f'restart {done}: ok', flush=True)
        if failure is None:
            shutil.rmtree(run_dir, ignore_errors=True)
    print(f'stress_vision_restarts: {done} restarts')
    print(f'stress_vision_restart_failures: {0 if failure is None else 1} '
          f'failures{"" if failure is None else " (" + failure + ")"}')
    print(f'stress_vision_restart_wall_time: {time.monotonic() - started:.0f} s')
    return 0 if failure is None else 1


if __name__ == '__main__':
    sys.exit(main())
