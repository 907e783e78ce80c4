"""
Chunk compression of the recorded stereo images: bytes and recorder CPU per image, per codec.

Renders stereo pairs of experiment case 2 with snake_sim.cameras.renderer (the robot moving down
y as in the run) in two scenes: the simulator's (noise sigma 2 grey levels, from its noise pool)
and a real-looking one (noise sigma 6 drawn afresh per image, a 0.7 px blur, a 10 % lighting
gradient), and compresses each image as the MCAP writer compresses a chunk (lz4.frame, as
mcap's lz4; zstandard at levels 1, 3 = mcap's zstd, 6, 9).  An image (640x480 BGR, 921600 bytes)
is more than a chunk (768 KiB), so a chunk holds about one image.  CPU is process time per
image; ``cpu_share`` is that times the image rate (2 cameras x 60 Hz) in cores.  ``disk_30s``
is the images of 30 s at that rate.

Run: ``python bench/bench_compression.py``.  Prints ``name: value unit`` lines on stdout only
(progress on stderr).  Figures of a run and the choice made from them: docs/recording.md.
"""
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import lz4.frame  # noqa: E402
import numpy as np  # noqa: E402
from snake_sim.cameras.renderer import StereoRenderer  # noqa: E402
from snake_sim.experiment import load_experiment  # noqa: E402
import zstandard  # noqa: E402

CONFIG = os.path.join(REPO, 'config', 'vision')
PAIRS = 12
IMAGE_RATE = 2 * 60.0             # images per second: two cameras at camera_rate 60 Hz
RUN_SECONDS = 30.0
SCENES = {
    'rendered': {'noise_sigma': 2.0},
    'real_looking': {'noise_sigma': 6.0, 'noise_pool': False, 'blur_sigma': 0.7,
                     'lighting_gradient': 0.1},
}
CODECS = {
    'lz4': lz4.frame.compress,
    **{f'zstd{level}': zstandard.ZstdCompressor(level=level).compress for level in (1, 3, 6, 9)},
}


def progress(message):
    print(message, file=sys.stderr, flush=True)


def render_images(scene_changes, pairs=PAIRS):
    experiment = load_experiment('case2')
    renderer = StereoRenderer.from_files(
        os.path.join(CONFIG, 'cameras.yaml'), os.path.join(CONFIG, 'extrinsics.yaml'),
        os.path.join(CONFIG, 'markers.yaml'), experiment.robot_path,
        os.path.join(CONFIG, 'scene.yaml')).with_scene(**scene_changes)
    rng = np.random.default_rng(1)
    images = []
    for index in range(pairs):
        q = np.array(experiment.initial_q, dtype=float)
        q[1] -= 0.01 * index           # 1 cm per pair down y (the trajectory's 0.01 m/s)
        images.extend(image.tobytes() for image in renderer.render(q, rng))
    return images


def measure(images, compress, repeats=5):
    """
    Return (mean bytes per image, CPU ms per image).

    The CPU time is the least of ``repeats`` passes, as the other processes on a shared machine
    only ever add to it.
    """
    compress(images[0])              # warm-up (allocations, tables)
    cpu = []
    for _ in range(repeats):
        start = time.process_time()
        sizes = [len(compress(image)) for image in images]
        cpu.append(time.process_time() - start)
    return float(np.mean(sizes)), 1e3 * min(cpu) / len(images)


def main():
    for scene, changes in SCENES.items():
        progress(f'rendering {PAIRS} pairs: {scene} {changes}')
        images = render_images(changes)
        raw = len(images[0])
        print(f'{scene}_raw_image: {raw} bytes')
        for codec, compress in CODECS.items():
            size, cpu_ms = measure(images, compress)
            print(f'{scene}_{codec}_bytes_per_image: {size:.0f} bytes')
            print(f'{scene}_{codec}_ratio: {raw / size:.2f} x')
            print(f'{scene}_{codec}_cpu_per_image: {cpu_ms:.2f} ms')
            print(f'{scene}_{codec}_cpu_share: {cpu_ms * IMAGE_RATE / 1e3:.2f} cores')
            print(f'{scene}_{codec}_disk_30s: {size * IMAGE_RATE * RUN_SECONDS / 1e6:.0f} MB')
        sys.stdout.flush()


if __name__ == '__main__':
    main()
