"""``snake paper``: the CSV contract and the figures."""
import csv
import os
import subprocess
import sys

import numpy as np
import pytest
from snake_control.cost import manipulabilities
from snake_control.scenario import load_scenario


def read_csv(path):
    """``(header, array)`` of a paper CSV."""
    with open(path, newline='', encoding='utf-8') as stream:
        reader = csv.reader(stream)
        header = next(reader)
        return header, np.array([[float(value) for value in row] for row in reader])


def test_snake_paper_writes_the_csv_and_figures(tmp_path, ros_env):
    completed = subprocess.run(
        [sys.executable, '-m', 'snake_cli.main', 'paper', '--case', 'case4', '--out',
         str(tmp_path)], capture_output=True, text=True, env=ros_env, timeout=300)
    assert completed.returncode == 0, completed.stderr
    header, rows = read_csv(tmp_path / 'case4.csv')
    assert header == (['t', 'x_h', 'y_h', 'theta_h'] + [f'phi_{j}' for j in range(1, 8)]
                      + [f'u_{k}' for k in range(1, 7)]
                      + ['manipulability_a', 'manipulability_b', 'V'])
    assert rows.shape == (301, len(header))
    assert np.allclose(rows[:, 0], np.arange(301) * 0.1)
    robot = load_scenario('case4').robot
    for row in rows[::50]:
        measures = manipulabilities(robot, row[1:11])
        assert row[header.index('manipulability_a')] == pytest.approx(measures.manipulability_a)
        assert row[header.index('manipulability_b')] == pytest.approx(measures.manipulability_b)
    for figure in ('case4_time_responses.png', 'case4_movement.png'):
        with open(tmp_path / figure, 'rb') as stream:
            assert stream.read(8) == b'\x89PNG\r\n\x1a\n'
        assert os.path.getsize(tmp_path / figure) > 20000
    summary = (tmp_path / 'summary.md').read_text()
    assert '| case4 |' in summary


def test_snake_paper_names_an_unknown_case(tmp_path, ros_env):
    completed = subprocess.run(
        [sys.executable, '-m', 'snake_cli.main', 'paper', '--case', 'case9', '--out',
         str(tmp_path)], capture_output=True, text=True, env=ros_env, timeout=60)
    assert completed.returncode == 2
    assert 'case9.yaml' in completed.stdout and 'Traceback' not in completed.stderr
