"""
``snake bag play`` timing on this machine: how closely the recorded intervals are kept.

Plays the tests' sample bag (200 JointState at ~5 ms, jittered, and a PoseStamped every 4th)
at ``--rate`` 1 and 2 to a subscriber in this process and compares the DDS source timestamps
(set by the player when it sent each message) with the recorded log times.  Prints
``name: value unit`` lines.  Wall-clock figures: they depend on the machine's load (the test
suite checks the order and that no message is ahead of the player's /clock, test_player.py).
"""
import os
import subprocess
import sys
import tempfile

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO_ROOT)

from test.snake_bag.support import write_sample_bag  # noqa: E402
from test.support import RosTestNode  # noqa: E402

import numpy as np  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402


def play_and_receive(folder, written, rate, env):
    from sensor_msgs.msg import JointState
    with RosTestNode('bench_player_subscriber') as ros:
        received = []
        ros.node.create_subscription(JointState, '/js',
                                     lambda data, info: received.append(info['source_timestamp']),
                                     QoSProfile(depth=1000), raw=True)
        expected = sum(1 for w in written if w[0] == '/js')
        subprocess.run([sys.executable, '-m', 'snake_cli.main', 'bag', 'play', folder,
                        '--topics', '/js', '--rate', str(rate), '--wait-for-subscribers', '20'],
                       env=env, check=True, capture_output=True, timeout=120)
        ros.spin_until(lambda: len(received) == expected, 30, what='all messages')
    recorded = [w[1] for w in written if w[0] == '/js']
    sent = np.array(sorted(received), dtype=float)
    errors = np.abs(np.diff(sent) * 1e-9 - np.diff(recorded) * 1e-9 / rate)
    span_ratio = (sent[-1] - sent[0]) / ((recorded[-1] - recorded[0]) / rate)
    return errors, span_ratio


def main():
    env = dict(os.environ, PYTHONUNBUFFERED='1', ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    env.setdefault('ROS_DOMAIN_ID', str(os.getpid() % 90 + 5))
    os.environ.update(env)
    with tempfile.TemporaryDirectory() as directory:
        folder = os.path.join(directory, 'sample')
        written = write_sample_bag(folder, count=200, period_ns=5_000_000)
        for rate in (1.0, 2.0):
            errors, span_ratio = play_and_receive(folder, written, rate, env)
            label = f'player_rate{rate:g}'
            print(f'{label}_interval_error_p50: {np.percentile(errors, 50) * 1e3:.3f} ms')
            print(f'{label}_interval_error_p90: {np.percentile(errors, 90) * 1e3:.3f} ms')
            print(f'{label}_interval_error_max: {errors.max() * 1e3:.3f} ms')
            print(f'{label}_span_over_recorded_span: {span_ratio:.4f} ratio', flush=True)


if __name__ == '__main__':
    main()
