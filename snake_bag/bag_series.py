"""
Time series of this system's topics, extracted from a bag (for ``plot`` and ``rerun``).

Topic names come from the contract (:mod:`msg_schemas.contract`).  Times are the MCAP log
times [s] relative to the first message of the bag; angles in radians; the head yaw is the
rotation about z of the PoseStamped's quaternion.  Messages are decoded with rosbags' CDR
deserializer (exact, no rclpy needed).
"""
from dataclasses import dataclass, field

from msg_schemas.contract import TOPICS
from msg_schemas.planar import quaternion_yaw
import numpy as np
from snake_bag.errors import BagReadError
from snake_bag.reader import BagReader


@dataclass
class Series:
    """
    Samples of one topic: ``times`` (N,), ``values`` (N, k), ``labels`` (k names).

    ``stamps`` (N,): the messages' header stamps on the same time base (``None`` for a message
    without a header).
    """

    times: np.ndarray
    values: np.ndarray
    labels: list = field(default_factory=list)
    stamps: np.ndarray = None

    def __len__(self):
        return len(self.times)


@dataclass
class RunSeries:
    start_ns: int
    head_pose: Series = None        # x_h, y_h, theta_h (theta unwrapped)
    joints: Series = None           # positions, labels = joint names
    command: Series = None          # velocities, labels = joint names
    metrics: Series = None          # controller_metrics
    reference: Series = None        # controller_reference
    missing: list = field(default_factory=list)
    true_head_pose: Series = None   # sim_true_head_pose (a simulated run only)
    joint_velocities: Series = None  # the joint states' velocities (when they carry them)
    #: controller_parameters: ``(time [s], YAML text)`` in bag order
    parameters: list = field(default_factory=list)


def _typestore():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def read_run(path):
    """:class:`RunSeries` of a bag; topics absent from it are listed in ``missing``."""
    store = _typestore()
    wanted = {key: TOPICS[key].name for key in ('head_pose', 'joint_states',
                                                'joint_velocity_command', 'controller_metrics',
                                                'controller_reference')}
    #: read when present, never reported missing
    optional = {key: TOPICS[key].name for key in ('sim_true_head_pose', 'controller_parameters')}
    with BagReader(path) as reader:
        present = {key: name for key, name in {**wanted, **optional}.items()
                   if name in reader.topics and reader.topics[name].message_count > 0}
        rows = {key: [] for key in present}
        stamps = {key: [] for key in present}
        velocities = []
        names = {}
        start = reader.start_ns
        by_name = {name: key for key, name in present.items()}
        for message in reader.messages(list(present.values())):
            key = by_name[message.topic]
            try:
                decoded = store.deserialize_cdr(message.data, reader.topics[message.topic]
                                                .type_name)
            except Exception as error:
                raise BagReadError(f'a {message.topic} message does not decode: '
                                   f'{type(error).__name__}: {error}') from None
            if key in ('head_pose', 'joint_states', 'sim_true_head_pose'):
                stamp = decoded.header.stamp
                stamp_ns = stamp.sec * 10**9 + stamp.nanosec
            if key in ('head_pose', 'sim_true_head_pose'):
                p = decoded.pose
                rows[key].append((message.log_time_ns, [p.position.x, p.position.y,
                                                        quaternion_yaw(p.orientation)]))
                stamps[key].append(stamp_ns)
            elif key == 'controller_parameters':
                rows[key].append((message.log_time_ns, decoded.data))
            elif key in ('joint_states', 'joint_velocity_command'):
                field_name = 'position' if key == 'joint_states' else 'velocity'
                labels = tuple(decoded.name)
                values = list(getattr(decoded, field_name))
                if len(values) != len(labels):
                    continue
                names.setdefault(key, labels)
                speeds = list(decoded.velocity) if key == 'joint_states' else []
                if labels != names[key]:
                    mapping = dict(zip(labels, values))
                    if not all(n in mapping for n in names[key]):
                        continue
                    values = [mapping[n] for n in names[key]]
                    if len(speeds) == len(labels):
                        speeds = [dict(zip(labels, speeds))[n] for n in names[key]]
                rows[key].append((message.log_time_ns, values))
                if key == 'joint_states':
                    stamps[key].append(stamp_ns)
                    velocities.append(speeds if len(speeds) == len(values) else None)
            else:
                labels = decoded.layout.dim[0].label if decoded.layout.dim else ''
                names.setdefault(key, tuple(s.strip() for s in labels.split(',') if s.strip()))
                rows[key].append((message.log_time_ns, list(decoded.data)))

    def series(key, unwrap_column=None):
        if key not in rows or not rows[key]:
            return None
        width = min(len(v) for _, v in rows[key])
        log_ns = np.array([t for t, _ in rows[key]], dtype=np.int64)
        values = np.array([v[:width] for _, v in rows[key]], dtype=float)
        if unwrap_column is not None and width > unwrap_column:
            values[:, unwrap_column] = unwrap_finite(values[:, unwrap_column])
        labels = list(names.get(key, ()))[:width]
        stamped = None
        if stamps.get(key):
            stamped = (np.array(stamps[key], dtype=np.int64) - start) * 1e-9
        return Series((log_ns - start) * 1e-9, values, labels, stamped)

    run = RunSeries(start, series('head_pose', unwrap_column=2), series('joint_states'),
                    series('joint_velocity_command'), series('controller_metrics'),
                    series('controller_reference', unwrap_column=2))
    run.missing = [wanted[key] for key in wanted if key not in present]
    run.true_head_pose = series('sim_true_head_pose', unwrap_column=2)
    if run.joints is not None and velocities and all(v is not None for v in velocities):
        run.joint_velocities = Series(run.joints.times, np.array(velocities, dtype=float),
                                      list(run.joints.labels), run.joints.stamps)
    run.parameters = [((t - start) * 1e-9, text) for t, text in rows.get(
        'controller_parameters', ())]
    return run


def activation_time(run):
    """
    Return the recorded controller's activation [s, the run's time base], or ``None``.

    From its metrics, whose ``t`` field is the time since activation (the median over the
    messages, so that one late message does not move it).
    """
    metrics = run.metrics
    if metrics is not None and 't' in metrics.labels:
        column = metrics.labels.index('t')
        return float(np.median(metrics.times - metrics.values[:, column]))
    return None


def unwrap_finite(angles):
    """
    ``np.unwrap`` of the finite entries of ``angles`` [rad]; NaN stays NaN.

    And does not spread to what follows, as it would through ``np.unwrap``.
    """
    angles = np.array(angles, dtype=float)
    finite = np.isfinite(angles)
    angles[finite] = np.unwrap(angles[finite])
    return angles


def resample(series, times, column=None):
    """``series`` interpolated at ``times`` (NaN outside its span / when absent)."""
    if series is None or len(series) == 0:
        shape = (len(times),) if column is not None else (len(times), 1)
        return np.full(shape, np.nan)
    values = series.values if column is None else series.values[:, [column]]
    out = np.empty((len(times), values.shape[1]))
    for index in range(values.shape[1]):
        out[:, index] = np.interp(times, series.times, values[:, index], left=np.nan,
                                  right=np.nan)
    return out[:, 0] if column is not None else out
