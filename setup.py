"""
ament_python package ``redundant_snake``.

Under colcon the console scripts land in ``install/redundant_snake/lib/redundant_snake/<exe>``
(``setup.cfg``), which is where ``ros2 run redundant_snake <exe>`` looks; ``pip install -e .``
into the project's venv puts the same executables on the venv's PATH.
"""
import os

from setuptools import find_packages, setup

PACKAGE = 'redundant_snake'
PYTHON_PACKAGES = ['snake_common', 'msg_schemas', 'snake_control', 'snake_driver', 'snake_vision',
                   'snake_bag', 'snake_sim', 'snake_view', 'snake_graph', 'snake_tune',
                   'snake_cli']


def share_tree(folder):
    """data_files entries installing ``folder`` (recursively) under share/<package>/."""
    entries = []
    for directory, _, files in os.walk(folder):
        if files:
            entries.append((os.path.join('share', PACKAGE, directory),
                            [os.path.join(directory, name) for name in sorted(files)]))
    return entries


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(include=[p for name in PYTHON_PACKAGES for p in (name, name + '.*')]),
    # the live viewer's page, served from the installed package
    package_data={'snake_view': ['web/*']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        *share_tree('config'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='redundant_snake maintainers',
    maintainer_email='maintainers@redundant-snake.invalid',
    description='Redundancy-controllable wheeled snake robot: model, control law, ROS 2 nodes.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'snake = snake_cli.main:main',
            'controller_node = snake_control.controller_node:main',
            'driver_node = snake_driver.driver_node:main',
            'snake-motor-emulator = snake_sim.boards.cli:main',
            'recorder_node = snake_bag.recorder_node:main',
            'snake_sim_node = snake_sim.sim_node:main',
            'vision_node = snake_vision.vision_node:main',
            'viewer_node = snake_view.viewer_node:main',
            'stereo_camera_sim_node = snake_sim.cameras.stereo_camera_sim_node:main',
        ],
    },
)
