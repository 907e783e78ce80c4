"""
Vision benchmark.

Pose accuracy over the field of view, stereo pairs processed per second (640x480 and 1280x1024,
full frame and window tracking), rendering time, and the image-stamp-to-pose-publish latency
through ROS between processes; the same accuracy grid and pairs per second for raw cameras through
a distorting lens with toe-in (``config/vision/cameras_raw.yaml``; the vision node rectifies the
centroids).  ``--processing``: only the pairs-per-second figures at 640x480 (rectified and raw),
for side-by-side runs.

Run: ``python bench/bench_vision.py``.  Prints ``name: value unit`` lines on stdout only
(progress on stderr).  Targets (issue 4): >= 500 pairs/s at 640x480 with tracking, >= 150 full
frame, median latency < 5 ms; accuracy RMS < 1 mm / 0.3 deg, max < 5 mm / 2 deg.  Figures of a
run: docs/vision.md, section 4.
"""
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from snake_control.robot import load_robot  # noqa: E402
from snake_sim.cameras.renderer import load_scene, StereoRenderer  # noqa: E402
from snake_vision.accuracy import common_view, evaluate, pose_grid  # noqa: E402
from snake_vision.camera_model import load_stereo_rig, StereoIntrinsics, StereoRig  # noqa: E402
from snake_vision.frame_processor import StereoFrameProcessor  # noqa: E402
from snake_vision.image_conversion import array_to_image  # noqa: E402
from snake_vision.marker_config import load_marker_layout  # noqa: E402

CONFIG = os.path.join(REPO, 'config')


def progress(message):
    print(message, file=sys.stderr, flush=True)


def renderer_at(width, height):
    rig = load_stereo_rig(os.path.join(CONFIG, 'vision', 'cameras.yaml'),
                          os.path.join(CONFIG, 'vision', 'extrinsics.yaml'))
    base = rig.intrinsics
    fx = (width / 2.0) / math.tan(math.radians(30.0))       # the same 60 deg horizontal FOV
    intrinsics = StereoIntrinsics(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0,
                                  base.baseline, base.left_frame_id, base.right_frame_id)
    return StereoRenderer(StereoRig(intrinsics, rig.extrinsics),
                          load_marker_layout(os.path.join(CONFIG, 'vision', 'markers.yaml')),
                          load_robot(os.path.join(CONFIG, 'robots', 'seven_link.yaml')),
                          load_scene(os.path.join(CONFIG, 'vision', 'scene.yaml')))


def sequence(renderer, frames, rng):
    """
    Image message pairs of the head moving on a small circle.

    60 Hz steps), back and forth so that consecutive frames are always close (as for a tracked
    camera stream.
    """
    pairs = []
    joints = [0.3, -0.2, 0.4, 0.1, -0.3, 0.2]
    for k in range(frames):
        angle = 2 * math.pi * k / 600.0
        q = [0.5 + 0.2 * math.cos(angle), 0.8 + 0.2 * math.sin(angle), angle - math.pi / 2,
             *joints]
        left, right = renderer.render(np.array(q), rng)
        pairs.append((array_to_image(left, 'bgr8'), array_to_image(right, 'bgr8')))
    return pairs + pairs[::-1]


def pairs_per_second(renderer, pairs, tracking, repeat):
    processor = StereoFrameProcessor(renderer.layout, renderer.rig.extrinsics, tracking=tracking)
    for side, info in enumerate(renderer.camera_info_messages()):
        processor.set_camera_info(side, info)
    for left, right in pairs[:5]:
        processor.process(left, right)
    durations = []
    for _ in range(repeat):
        for left, right in pairs:
            start = time.perf_counter()
            processor.process(left, right)
            durations.append(time.perf_counter() - start)
    return len(durations) / sum(durations), float(np.median(durations))


def render_time(renderer, rng, count=60):
    q = np.array([0.5, 0.8, 1.0, 0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    renderer.render(q, rng)
    start = time.perf_counter()
    for _ in range(count):
        renderer.render(q, rng)
    return (time.perf_counter() - start) / count


def ros_latency(seconds=5.0):
    """
    Return the median and 90th percentile of the vision node's own stamp-to-publish latency.

    With the simulated cameras at 60 Hz in another process, from its diagnostics.
    """
    from msg_schemas.contract import TOPICS
    import rclpy
    from rclpy.node import Node
    env = dict(os.environ)
    env.setdefault('AMENT_PREFIX_PATH', os.path.dirname(os.path.dirname(sys.executable)))
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env.setdefault('ROS_DOMAIN_ID', str(np.random.default_rng().integers(1, 101)))
    os.environ.update({k: env[k] for k in ('AMENT_PREFIX_PATH', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                                           'ROS_DOMAIN_ID')})
    processes = [subprocess.Popen([sys.executable, '-m', module, *args], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                 for module, args in (('snake_vision.vision_node', []),
                                      ('snake_sim.cameras.stereo_camera_sim_node',
                                       ['--ros-args', '-p', 'motion:=circle']))]
    rclpy.init()
    node = Node('bench_vision_latency')
    poses, diagnostics = [], []
    spec = TOPICS['head_pose']
    node.create_subscription(spec.message_class(), spec.name,
                             lambda m: poses.append(time.time_ns() - (m.header.stamp.sec * 10**9
                                                                      + m.header.stamp.nanosec)),
                             spec.subscription_qos_profile())
    spec = TOPICS['diagnostics']
    node.create_subscription(spec.message_class(), spec.name, diagnostics.append,
                             spec.subscription_qos_profile())
    try:
        deadline = time.monotonic() + 30.0
        while not poses and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        first = len(poses)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
        last = len(poses)
        diagnostics.clear()
        deadline = time.monotonic() + 5.0
        while not diagnostics and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        for process in processes:
            process.send_signal(signal.SIGINT)
        for process in processes:
            process.wait(timeout=20)
        node.destroy_node()
        rclpy.try_shutdown()
    values = {kv.key: kv.value for kv in diagnostics[-1].status[0].values} if diagnostics else {}
    received = np.array(poses[first:last]) * 1e-6
    return values, received, (last - first) / seconds


def raw_renderer():
    rig = load_stereo_rig(os.path.join(CONFIG, 'vision', 'cameras_raw.yaml'),
                          os.path.join(CONFIG, 'vision', 'extrinsics.yaml'))
    base = renderer_at(640, 480)
    return StereoRenderer(rig, base.layout, base.robot, base.scene)


def processing(rng, raw=True):
    """Pairs per second at 640x480, rectified (and raw through the lens)."""
    renderers = [('', renderer_at(640, 480))] + ([('_raw_lens', raw_renderer())] if raw else [])
    for suffix, renderer in renderers:
        pairs = sequence(renderer, 60, rng)
        for tracking, name in ((True, 'tracking'), (False, 'full_frame')):
            rate, median = pairs_per_second(renderer, pairs, tracking, repeat=3 if tracking else 1)
            print(f'vision_pairs_per_second_640x480{suffix}_{name}: {rate:.0f} pairs/s')
            print(f'vision_pair_process_time_median_640x480{suffix}_{name}: {median * 1e3:.3f} ms')


def print_pair_rates(renderer, pairs, label):
    """Print pairs per second and the median pair time, with and without tracking."""
    for tracking, name in ((True, 'tracking'), (False, 'full_frame')):
        rate, median = pairs_per_second(renderer, pairs, tracking, repeat=3 if tracking else 1)
        print(f'vision_pairs_per_second_{label}_{name}: {rate:.0f} pairs/s')
        print(f'vision_pair_process_time_median_{label}_{name}: {median * 1e3:.3f} ms')


def main():
    rng = np.random.default_rng(11)
    if '--processing' in sys.argv[1:]:
        processing(rng)
        return 0
    renderer = renderer_at(640, 480)
    progress('accuracy grid ...')
    region = common_view(renderer, renderer.layout.height, margin=0.08)
    report = evaluate(renderer, pose_grid(region, 7, 5, 8), rng)
    for line in report.lines():
        print(line)
    progress('accuracy grid through the raw lens ...')
    raw = raw_renderer()
    report = evaluate(raw, pose_grid(region, 7, 5, 8), rng)
    for line in report.lines('vision_accuracy_raw_lens'):
        print(line)
    print(f'vision_render_pair_time_640x480_raw_lens: {render_time(raw, rng) * 1e3:.2f} ms')
    pairs = sequence(raw, 60, rng)
    print_pair_rates(raw, pairs, '640x480_raw_lens')
    for width, height in ((640, 480), (1280, 1024)):
        resolution = f'{width}x{height}'
        scaled = renderer_at(width, height)
        print(f'vision_render_pair_time_{resolution}: {render_time(scaled, rng) * 1e3:.2f} ms')
        progress(f'rendering a {resolution} sequence ...')
        pairs = sequence(scaled, 60, rng)
        print_pair_rates(scaled, pairs, resolution)
    progress('latency through ROS (simulated cameras at 60 Hz, separate processes) ...')
    values, received, rate = ros_latency()
    for key, name in (('latency_median_ms', 'vision_latency_stamp_to_publish_median'),
                      ('latency_max_ms', 'vision_latency_stamp_to_publish_max'),
                      ('processing_median_ms', 'vision_latency_arrival_to_publish_median'),
                      ('processing_max_ms', 'vision_latency_arrival_to_publish_max')):
        print(f'{name}: {values.get(key, "nan")} ms')
    if received.size:
        print(f'vision_latency_stamp_to_subscriber_median: {np.median(received):.2f} ms')
    print(f'vision_poses_per_second_ros: {rate:.1f} poses/s')
    print(f'vision_detection_rate_ros: {values.get("detection_rate", "nan")} fraction')
    return 0


if __name__ == '__main__':
    sys.exit(main())
