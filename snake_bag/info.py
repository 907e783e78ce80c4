"""``snake bag info``: what ``ros2 bag info`` shows, plus the MCAP chunk compression (no rclpy)."""
import datetime

from snake_bag import rosbag2_format as fmt


def _size(num_bytes):
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if num_bytes < 1024 or unit == 'GiB':
            return f'{num_bytes:.1f} {unit}' if unit != 'B' else f'{num_bytes} B'
        num_bytes /= 1024.0


def _stamp(ns):
    moment = datetime.datetime.fromtimestamp(ns / 1e9)
    return f'{moment:%b %d %Y %H:%M:%S}.{int(ns % 1_000_000_000):09d} ({ns / 1e9:.9f})'


def info_text(reader):
    """Return the report for an open :class:`snake_bag.reader.BagReader`."""
    files = ', '.join(h.path.rsplit('/', 1)[-1] for h in reader.files)
    lines = [
        f'Files:             {files}',
        f'Bag size:          {_size(reader.size_bytes)}',
        f'Storage id:        {fmt.STORAGE_IDENTIFIER}',
        f'ROS Distro:        {(reader.metadata or {}).get("ros_distro", "unknown")}',
        f'Duration:          {reader.duration_ns * 1e-9:.9f}s',
    ]
    if reader.message_count:
        lines += [f'Start:             {_stamp(reader.start_ns)}',
                  f'End:               {_stamp(reader.end_ns)}']
    lines += [f'Messages:          {reader.message_count}',
              f'Compression:       {", ".join(reader.compressions) or "none"} (MCAP chunks)']
    topics = sorted(reader.topics.values(), key=lambda t: t.name)
    width = max([len(t.name) for t in topics] + [1])
    type_width = max([len(t.type_name) for t in topics] + [1])
    for index, topic in enumerate(topics):
        prefix = 'Topic information: ' if index == 0 else ' ' * 19
        lines.append(f'{prefix}Topic: {topic.name:<{width}}'
                     f' | Type: {topic.type_name:<{type_width}}'
                     f' | Count: {topic.message_count:>7} | Rate: {topic.rate_hz:8.2f} Hz'
                     f' | Serialization Format: {topic.serialization_format}')
    if not topics:
        lines.append('Topic information: (none)')
    return '\n'.join(lines)
