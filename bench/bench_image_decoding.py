"""
Camera encodings benchmark.

Per encoding, the cost of decoding one 640x480 image to what the detector reads, the message size,
the cost of a tracked stereo pair (both decodes and the measurement), and the pose accuracy over
the field of view (colour markers; brightness markers through mono8 / mono16; JPEG at three
qualities).

Run: ``python bench/bench_image_decoding.py``.  Prints ``name: value unit`` lines on stdout only
(progress on stderr).  Targets (issue 11): the accuracy of issue 4 in every encoding, RMS < 1 mm
/ 0.3 deg, max < 5 mm / 2 deg.  Figures of a run: docs/vision.md, section 5.
"""
import os
import sys
import time
from types import SimpleNamespace

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

import numpy as np  # noqa: E402
from snake_common.config import config_path  # noqa: E402
from snake_sim.cameras.renderer import StereoRenderer  # noqa: E402
from snake_vision.accuracy import common_view, evaluate, geometry_of, pose_grid  # noqa: E402
from snake_vision.blob_detection import FrameImage  # noqa: E402
from snake_vision.image_encodings import (  # noqa: E402
    compress_bgr, encode_bgr, ENCODINGS, frame_array)
from snake_vision.marker_config import layout_from_dict  # noqa: E402
from snake_vision.marker_tracker import MarkerTracker  # noqa: E402
import yaml  # noqa: E402

# One of each decoder (uyvy / yuyv are yuv422 / yuv422_yuy2 by another name).
RAW = [name for name in ENCODINGS if name not in ('uyvy', 'yuyv')]
COMPRESSED = {'png': ('png', 95), 'jpeg95': ('jpeg', 95), 'jpeg90': ('jpeg', 90),
              'jpeg75': ('jpeg', 75)}


def progress(message):
    print(message, file=sys.stderr, flush=True)


def renderer_of(layout=None):
    renderer = StereoRenderer.from_files(
        config_path('vision', 'cameras.yaml'), config_path('vision', 'extrinsics.yaml'),
        config_path('vision', 'markers.yaml'), config_path('robots', 'seven_link.yaml'),
        config_path('vision', 'scene.yaml'))
    if layout is None:
        return renderer
    return StereoRenderer(renderer.rig, layout, renderer.robot, renderer.scene)


def message_of(bgr, name):
    """Return the Image / CompressedImage fields a camera in ``name`` sends of ``bgr``."""
    if name in COMPRESSED:
        codec, quality = COMPRESSED[name]
        image_format, data = compress_bgr(bgr, codec, quality)
        return SimpleNamespace(format=image_format, data=data)
    rows = encode_bgr(bgr, name)
    return SimpleNamespace(encoding=name, width=bgr.shape[1], height=bgr.shape[0],
                           step=rows.shape[1], is_bigendian=0, data=rows.tobytes())


def median_us(function, repeats):
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return float(np.median(samples)) * 1e6


def costs(renderer, names, repeats=200, suffix=''):
    """Decode and tracked-pair cost lines per encoding (``suffix``: of the tracked pair)."""
    lines = []
    q = np.array([0.5, 0.8, 0.4, 0.3, -0.2, 0.4, 0.1, -0.3, 0.2])
    left, right = renderer.render(q, np.random.default_rng(1))
    geometry = geometry_of(renderer)
    for name in names:
        messages = message_of(left, name), message_of(right, name)
        decode = median_us(lambda: frame_array(messages[0]), repeats)
        tracker = MarkerTracker(renderer.layout, tracking=True)

        def pair():
            return tracker.measure(geometry, FrameImage(*frame_array(messages[0])),
                                   FrameImage(*frame_array(messages[1])))
        pair()                                  # lock the tracking windows
        tracked = median_us(pair, repeats)
        lines += [f'decode_640x480_{name}: {decode:.1f} us',
                  f'message_bytes_640x480_{name}: {len(messages[0].data)} bytes',
                  f'tracked_pair_640x480_{name}{suffix}: {tracked:.1f} us']
        progress(f'{name}: decode {decode:.0f} us, tracked pair {tracked:.0f} us')
    return lines


def brightness_layout():
    data = yaml.safe_load(open(config_path('vision', 'markers.yaml')))['markers']
    data.update(detection='brightness', diameter=0.012, brightness_threshold=200,
                items=[{'name': n, 'distance_along_link': s, 'render_bgr': [255, 255, 255]}
                       for n, s in (('a', 0.008), ('b', 0.026), ('c', 0.058))])
    return layout_from_dict(data)


def accuracy(renderer, names, prefix, grid=(5, 4, 4)):
    poses = pose_grid(common_view(renderer, renderer.layout.height, 0.08), *grid)
    lines = []
    for name in names:
        codec, quality = COMPRESSED.get(name, (name, 95))
        report = evaluate(renderer, poses, np.random.default_rng(11), encoding=codec,
                          jpeg_quality=quality)
        progress(f'{prefix} {name}: {report.lines()[2:4]}')
        if report.position_errors:
            lines += report.lines(f'{prefix}_{name}')
        else:
            lines.append(f'{prefix}_{name}_failures: {len(report.failures)} count')
    return lines


def main():
    colour = renderer_of()
    bright = renderer_of(brightness_layout())
    mono = ['mono8', 'mono16']
    lines = costs(colour, [n for n in RAW if n not in mono] + list(COMPRESSED))
    lines += costs(bright, mono, suffix='_brightness_markers')
    lines += accuracy(colour, ['bgr8'] + [n for n in RAW if n not in ('bgr8', 'mono8', 'mono16')]
                      + list(COMPRESSED), 'vision_accuracy_colour')
    lines += accuracy(bright, ['bgr8', 'mono8', 'mono16', 'jpeg95'],
                      'vision_accuracy_brightness')
    for line in lines:
        print(line)


if __name__ == '__main__':
    main()
