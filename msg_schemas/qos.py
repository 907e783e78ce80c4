"""
QoS in the two forms the project meets, and history depth from a rate: the one copy of each.

- the rosbag2 form (``metadata.yaml`` version 9, the MCAP channel metadata
  ``offered_qos_profiles``): a dict with policies as rmw names (``keep_last``, ``reliable``,
  ``transient_local``, ``automatic``...), ``depth``, and durations as ``{sec, nsec}``
  (infinite = 9223372036 s 854775807 ns);
- ``rclpy.qos.QoSProfile``, for publishers and subscriptions (:func:`profile_from_dict`,
  :func:`profile_to_dict`; these two import rclpy when called, nothing else here does).

    >>> qos_profile_dict(reliability='best_effort', depth=5)['reliability']
    'best_effort'
    >>> depth_for_rate(60.0, seconds=0.5)
    30
"""
import math

from msg_schemas.errors import QosError

#: RMW_DURATION_INFINITE as rosbag2 writes it.
INFINITE_SEC = 9223372036
INFINITE_NSEC = 854775807
INFINITE_NS = INFINITE_SEC * 1_000_000_000 + INFINITE_NSEC

#: Policy names in the rosbag2 form; a name's index is its rmw enum value (bags of version <= 8
#: wrote the integers), except for liveliness (see ``_LIVELINESS_BY_INT``).
HISTORY_NAMES = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY_NAMES = ('system_default', 'reliable', 'best_effort', 'unknown', 'best_available')
DURABILITY_NAMES = ('system_default', 'transient_local', 'volatile', 'unknown', 'best_available')
LIVELINESS_NAMES = ('system_default', 'automatic', 'manual_by_topic', 'unknown',
                    'best_available')

_LIVELINESS_BY_INT = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node',
                      3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}


def duration_to_yaml(nanoseconds):
    """``{sec, nsec}`` of a duration in ns (``None`` or >= the infinite value = infinite)."""
    if nanoseconds is None or nanoseconds >= INFINITE_NS:
        return {'sec': INFINITE_SEC, 'nsec': INFINITE_NSEC}
    return {'sec': int(nanoseconds) // 1_000_000_000, 'nsec': int(nanoseconds) % 1_000_000_000}


def duration_from_yaml(node, field):
    """Duration in ns from ``{sec, nsec}``; ``None`` for infinite (incl. the Foxy values)."""
    try:
        sec, nsec = int(node['sec']), int(node['nsec'])
    except (KeyError, TypeError, ValueError, OverflowError):
        raise QosError(f'QoS field {field!r} must be a map with integer sec and nsec, '
                       f'got {node!r}') from None
    if (sec, nsec) in ((INFINITE_SEC, INFINITE_NSEC), (0x7FFFFFFF, 0xFFFFFFFF),
                       (0x7FFFFFFF, 0x7FFFFFFF)) or sec * 1_000_000_000 + nsec >= INFINITE_NS:
        return None
    return sec * 1_000_000_000 + nsec


def qos_profile_dict(history='keep_last', depth=10, reliability='reliable',
                     durability='volatile', deadline_ns=None, lifespan_ns=None,
                     liveliness='automatic', liveliness_lease_duration_ns=None,
                     avoid_ros_namespace_conventions=False):
    """One offered QoS profile in rosbag2's version-9 form (ordered like qos.cpp)."""
    return {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': duration_to_yaml(deadline_ns),
        'lifespan': duration_to_yaml(lifespan_ns),
        'liveliness': liveliness,
        'liveliness_lease_duration': duration_to_yaml(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def _policy_name(value, names, field):
    """Return a policy as its rmw name, from the name or (version <= 8) the rmw enum integer."""
    if isinstance(value, int) and not isinstance(value, bool):
        by_int = _LIVELINESS_BY_INT if names is LIVELINESS_NAMES else dict(enumerate(names))
        if value not in by_int:
            raise QosError(f'QoS {field} {value!r} is not a known rmw enum value')
        return by_int[value]
    text = str(value).lower()
    if text not in names:
        raise QosError(f'QoS {field} {value!r} is not one of {list(names)}')
    return text


def qos_profile_dict_from_yaml(entry):
    """
    Return one offered profile as read from YAML, in the form of :func:`qos_profile_dict`.

    The YAML has version 9 names or version <= 8 integers; missing policies are ``unknown``,
    missing durations infinite.  :class:`QosError` names a bad field.

    >>> qos_profile_dict_from_yaml({'history': 1, 'depth': 5, 'reliability': 2})['reliability']
    'best_effort'
    """
    infinite = {'sec': INFINITE_SEC, 'nsec': INFINITE_NSEC}
    try:
        depth = int(entry.get('depth', 0))
    except (TypeError, ValueError, OverflowError):
        raise QosError(f'QoS depth {entry.get("depth")!r} is not an integer') from None
    return qos_profile_dict(
        history=_policy_name(entry.get('history', 'unknown'), HISTORY_NAMES, 'history'),
        depth=depth,
        reliability=_policy_name(entry.get('reliability', 'unknown'), RELIABILITY_NAMES,
                                 'reliability'),
        durability=_policy_name(entry.get('durability', 'unknown'), DURABILITY_NAMES,
                                'durability'),
        deadline_ns=duration_from_yaml(entry.get('deadline', infinite), 'deadline'),
        lifespan_ns=duration_from_yaml(entry.get('lifespan', infinite), 'lifespan'),
        liveliness=_policy_name(entry.get('liveliness', 'unknown'), LIVELINESS_NAMES,
                                'liveliness'),
        liveliness_lease_duration_ns=duration_from_yaml(
            entry.get('liveliness_lease_duration', infinite), 'liveliness_lease_duration'),
        avoid_ros_namespace_conventions=bool(entry.get('avoid_ros_namespace_conventions', False)))


def depth_for_rate(rate_hz, seconds=1.0, minimum=10, maximum=5000):
    """History depth holding ``seconds`` of messages at ``rate_hz``."""
    if not rate_hz or not math.isfinite(rate_hz) or rate_hz <= 0:
        return minimum
    return int(max(minimum, min(maximum, math.ceil(rate_hz * seconds))))


def profile_from_dict(qos):
    """
    Return an ``rclpy.qos.QoSProfile`` from the rosbag2 form (``depth`` 0 is taken as 1).

    Only what rmw can take is set: keep-last history of ``depth``, reliability and durability
    (best effort / transient local where named, else reliable / volatile), the finite deadline,
    lifespan and liveliness lease, and manual-by-topic liveliness where named.  The rest stays
    rmw's default, which a publisher's reported QoS shows as infinite durations and automatic
    liveliness: an offer made from a recorded one is reported back as it was recorded.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )
    profile = QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=max(1, int(qos.get('depth', 10))),
        reliability=(ReliabilityPolicy.BEST_EFFORT if qos.get('reliability') == 'best_effort'
                     else ReliabilityPolicy.RELIABLE),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL
                    if qos.get('durability') == 'transient_local' else DurabilityPolicy.VOLATILE))
    for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        if field in qos:
            nanoseconds = duration_from_yaml(qos[field], field)
            if nanoseconds is not None and nanoseconds > 0:
                setattr(profile, field, Duration(nanoseconds=nanoseconds))
    if qos.get('liveliness') == 'manual_by_topic':
        profile.liveliness = LivelinessPolicy.MANUAL_BY_TOPIC
    return profile


def profile_to_dict(profile):
    """
    Return an rclpy ``QoSProfile`` in the rosbag2 form.

    E.g. a publisher's offer from ``get_publishers_info_by_topic``.
    """
    def nanoseconds(duration):
        return getattr(duration, 'nanoseconds', None)
    return qos_profile_dict(
        history=profile.history.name.lower(), depth=profile.depth,
        reliability=profile.reliability.name.lower(), durability=profile.durability.name.lower(),
        deadline_ns=nanoseconds(profile.deadline), lifespan_ns=nanoseconds(profile.lifespan),
        liveliness=profile.liveliness.name.lower(),
        liveliness_lease_duration_ns=nanoseconds(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)
