"""
``snake paper``: reproduce the paper's simulations (section VI), CSV and figures per case.

    snake paper --case case2 --out out/paper        # one case
    snake paper --case all --out out/paper          # cases 1-4 and case1_as_printed

For each case it writes ``<case>.csv`` (header
``t,x_h,y_h,theta_h,phi_1,...,phi_{n-1},u_1,...,u_p,manipulability_a,manipulability_b,V``, one row
every 0.1 s over 0-30 s), ``<case>_time_responses.png`` (as Figs. 5, 6, 8), ``<case>_movement.png``
(as Fig. 7), and ``summary.csv`` / ``summary.md`` with the final, minimum and 20-30 s mean
normalized manipulability of A.
"""
import csv
import os

import numpy as np

PAPER_CASES = ('case1', 'case2', 'case3', 'case4', 'case1_as_printed')


def csv_header(robot):
    """Return the CSV header for ``robot``: q, then u, then the diagnostics."""
    return (['t', 'x_h', 'y_h', 'theta_h'] + [f'phi_{j}' for j in range(1, robot.links)]
            + [f'u_{k}' for k in range(1, robot.input_dim + 1)]
            + ['manipulability_a', 'manipulability_b', 'V'])


def write_csv(path, result):
    """Write a :class:`~snake_control.simulation.SimulationResult` as the paper CSV."""
    with open(path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.writer(stream)
        writer.writerow(csv_header(result.robot))
        for row in range(result.times.size):
            writer.writerow([f'{result.times[row]:.3f}']
                            + [repr(float(v)) for v in result.q[row]]
                            + [repr(float(v)) for v in result.u[row]]
                            + [repr(float(result.manipulability_a[row])),
                               repr(float(result.manipulability_b[row])),
                               repr(float(result.cost[row]))])


def summarize(name, result):
    """
    Figures of merit of one run.

    Manipulability of A (final, min, mean over 20-30 s), head tracking error after 5 s.
    """
    late = result.times >= 20.0 - 1e-9
    settled = result.times >= 5.0 - 1e-9
    return {
        'case': name,
        'final_manipulability_a': float(result.manipulability_a[-1]),
        'min_manipulability_a': float(result.manipulability_a.min()),
        'mean_manipulability_a_20_30s': float(result.manipulability_a[late].mean()),
        'max_head_error_after_5s_m': float(np.linalg.norm(result.error[settled, :2],
                                                          axis=1).max()),
    }


def run_case(name, out_dir, figures=True):
    """Simulate scenario ``name``, write its CSV (and figures); return its summary row."""
    from snake_control.scenario import load_scenario
    from snake_control.simulation import simulate_scenario

    scenario = load_scenario(name)
    result = simulate_scenario(scenario)
    os.makedirs(out_dir, exist_ok=True)
    write_csv(os.path.join(out_dir, f'{scenario.name}.csv'), result)
    if figures:
        from snake_control.figures import plot_body_snapshots, plot_time_responses
        robot = scenario.robot
        title = f'{scenario.name} - {scenario.description}'
        plot_time_responses(
            os.path.join(out_dir, f'{scenario.name}_time_responses.png'), title, result.times,
            result.q[:, :3], result.q[:, 3:], result.manipulability_a, result.manipulability_b,
            result.u, head_reference=result.w_desired[:, :3],
            input_labels=[f"u_{k} (phi_{j}')" for k, j in enumerate(robot.active_joints, 1)])
        plot_body_snapshots(
            os.path.join(out_dir, f'{scenario.name}_movement.png'), title, robot, result.times,
            result.q, snapshot_times=np.linspace(0.0, scenario.duration, 4))
    return summarize(scenario.name, result)


def write_summary(out_dir, rows):
    keys = list(rows[0])
    with open(os.path.join(out_dir, 'summary.csv'), 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, keys)
        writer.writeheader()
        writer.writerows(rows)
    lines = ['| case | final manipulability of A | min manipulability of A | '
             'mean over 20-30 s | max head error after 5 s [m] |', '|---|---|---|---|---|']
    lines += [f'| {row["case"]} | {row["final_manipulability_a"]:.3f} | '
              f'{row["min_manipulability_a"]:.3f} | {row["mean_manipulability_a_20_30s"]:.3f} | '
              f'{row["max_head_error_after_5s_m"]:.1e} |' for row in rows]
    with open(os.path.join(out_dir, 'summary.md'), 'w', encoding='utf-8') as stream:
        stream.write('\n'.join(lines) + '\n')
    return '\n'.join(lines)


def run(args):
    from snake_control.errors import ScenarioError
    names = list(PAPER_CASES) if args.case == 'all' else [args.case]
    rows = []
    for name in names:
        print(f'simulating {name} ...', flush=True)
        try:
            rows.append(run_case(name, args.out, figures=not args.no_figures))
        except ScenarioError as error:
            print(f'snake paper: {error}')
            return 2
    print(write_summary(args.out, rows))
    print(f'results in {os.path.abspath(args.out)}')
    return 0


def add_parser(subparsers):
    parser = subparsers.add_parser(
        'paper', help="reproduce the paper's simulations (cases 1-4, case1_as_printed)",
        description=__doc__.split('\n\n')[0])
    parser.add_argument('--case', default='all',
                        help=f'scenario name in config/scenarios or a YAML path, or "all" '
                             f'({", ".join(PAPER_CASES)})')
    parser.add_argument('--out', default='out/paper', help='output folder (default out/paper)')
    parser.add_argument('--no-figures', action='store_true', help='write the CSV only')
    parser.set_defaults(func=run)
