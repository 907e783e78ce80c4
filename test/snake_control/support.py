"""
Robots the model tests run on (the paper's two, and random valid descriptions).

And the controller node built in-process.
"""
import contextlib
import os

import numpy as np
from snake_control.errors import RedundancyConditionError
from snake_control.robot import load_robot, RobotDescription

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), 'config', 'robots')


def paper_robots():
    return [load_robot(os.path.join(CONFIG, name)) for name in ('seven_link.yaml',
                                                                'eight_link.yaml')]


def random_valid_robots(count, seed=0, max_links=14):
    """``count`` random descriptions that satisfy conditions 1-4 and inequality (7)."""
    rng = np.random.default_rng(seed)
    robots = []
    while len(robots) < count:
        links = int(rng.integers(6, max_links + 1))
        passive = tuple(sorted(int(j) for j in rng.choice(
            np.arange(1, links - 1), size=int(rng.integers(0, 3)), replace=False)))
        wheelless = {1} | {j + 1 for j in passive}
        candidates = [i for i in range(2, links) if i not in wheelless]
        wheeled_count = int(rng.integers(0, len(candidates) + 1))
        wheeled = tuple(sorted({links} | {int(i) for i in rng.choice(
            candidates, size=wheeled_count, replace=False)}))
        robot = RobotDescription(links=links, half_link_length=float(rng.uniform(0.02, 0.1)),
                                 wheeled_links=wheeled, passive_joints=passive,
                                 name=f'random_{len(robots)}')
        try:
            robots.append(robot.validate())
        except RedundancyConditionError:
            continue
    return robots


def all_test_robots():
    return paper_robots() + random_valid_robots(12)


@contextlib.contextmanager
def controller_node_in_process(*ros_arguments):
    """
    Return a :class:`~snake_control.controller_node.ControllerNode` in its own rclpy context.

    Built with ``--ros-args *ros_arguments`` (not spun: its parameters are what a test reads).
    """
    import rclpy
    from snake_control.controller_node import ControllerNode
    context = rclpy.Context()
    rclpy.init(args=['controller_node', '--ros-args', *ros_arguments], context=context)
    try:
        node = ControllerNode(context=context)
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        context.try_shutdown()
