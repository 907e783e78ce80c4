"""
Incompatible-QoS events of one node's publishers and subscriptions, made visible.

A publisher and a subscription whose profiles do not match never connect and the middleware says
nothing on the topic itself; rmw raises an incompatible-QoS event on both endpoints instead.
:class:`IncompatibleQosReporter` hands out the event callbacks for a node's endpoints
(``event_callbacks=`` of ``create_subscription`` / ``create_publisher``) and turns each event into
a log line (at most one per topic and policy per ``period`` seconds; deferred to the next
diagnostics while discovery has not yet shown the peer) and a ``DiagnosticStatus``
naming the topic, the policy and both sides' profiles (docs/qos.md).

Imports rclpy when a reporter is made, not on import.

    >>> describe_profile({'reliability': 'best_effort', 'durability': 'volatile', 'depth': 5,
    ...                   'history': 'keep_last'})
    'best_effort/volatile/keep_last 5'
"""
from collections import deque, OrderedDict

from msg_schemas.qos import INFINITE_SEC, profile_to_dict


def describe_profile(qos):
    """
    Return a short text of a profile in the rosbag2 form.

    Reliability/durability/history depth (the history left out where unknown, as in a remote
    endpoint's graph info), then any set deadline, lifespan or liveliness lease [s] (0 and infinite
    mean unset) and a non-automatic liveliness.
    """
    text = f'{qos["reliability"]}/{qos["durability"]}'
    if qos.get('history') not in (None, 'unknown', 'system_default'):
        text += f'/{qos["history"]} {qos["depth"]}'
    for field in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        value = qos.get(field)
        if value and (value['sec'] or value['nsec']) and value['sec'] < INFINITE_SEC:
            text += f' {field} {value["sec"] + value["nsec"] * 1e-9:g} s'
    if qos.get('liveliness') not in (None, 'automatic', 'system_default'):
        text += f' liveliness {qos["liveliness"]}'
    return text


class IncompatibleQosReporter:
    """
    Collects a node's incompatible-QoS events; ``node_name`` names the diagnostics status.

    ``events`` maps ``(endpoint, topic)`` (``endpoint`` = ``'subscription'`` or
    ``'publisher'``) to the latest report text and the total count rmw gave; ``logged`` holds
    the most recent lines logged (for tests and post-mortem).
    """

    def __init__(self, node, node_name, period=2.0):
        self._node = node
        self._node_name = node_name
        self.period = float(period)
        self.events = OrderedDict()
        self._logged_at = {}
        self.logged = deque(maxlen=50)
        self._raw = {}
        self._unlogged = set()

    def subscription_callbacks(self, topic, profile):
        """``event_callbacks`` for a subscription to ``topic`` requesting ``profile``."""
        from rclpy.event_handler import SubscriptionEventCallbacks
        return SubscriptionEventCallbacks(
            incompatible_qos=lambda status: self.report('subscription', topic, profile, status))

    def publisher_callbacks(self, topic, profile):
        """``event_callbacks`` for a publisher on ``topic`` offering ``profile``."""
        from rclpy.event_handler import PublisherEventCallbacks
        return PublisherEventCallbacks(
            incompatible_qos=lambda status: self.report('publisher', topic, profile, status))

    def report(self, endpoint, topic, profile, status):
        """
        Record one event (``status`` has ``last_policy_kind`` and ``total_count``).

        Log it throttled; returns the text.
        """
        from rclpy.qos import qos_policy_name_from_kind
        policy = qos_policy_name_from_kind(status.last_policy_kind)
        self._raw[(endpoint, topic)] = (profile, policy, status.total_count)
        self._unlogged.add((endpoint, topic))
        text, peer_known = self._describe(endpoint, topic)
        if peer_known:
            self._log(endpoint, topic, policy, text)
        return text

    def _log(self, endpoint, topic, policy, text):
        self._unlogged.discard((endpoint, topic))
        now = self._node.get_clock().now().nanoseconds * 1e-9
        key = (endpoint, topic, policy)
        if now - self._logged_at.get(key, -float('inf')) >= self.period:
            self._logged_at[key] = now
            self.logged.append(text)
            self._node.get_logger().warning(text)

    def _describe(self, endpoint, topic):
        """
        Return the text of the latest event of an endpoint with the peers the graph now holds.

        And whether it holds any.
        """
        from rclpy.qos import qos_check_compatible, QoSCompatibility
        profile, policy, count = self._raw[(endpoint, topic)]
        own = describe_profile(profile_to_dict(profile))
        if endpoint == 'subscription':
            others = self._node.get_publishers_info_by_topic(topic)
            pairs = [(info, info.qos_profile, profile) for info in others]
            verbs, other_side = ('requests', 'offers'), 'publisher'
        else:
            others = self._node.get_subscriptions_info_by_topic(topic)
            pairs = [(info, profile, info.qos_profile) for info in others]
            verbs, other_side = ('offers', 'requests'), 'subscription'
        remote = [f'{other_side} {info.node_namespace.rstrip("/")}/{info.node_name} {verbs[1]} '
                  f'{describe_profile(profile_to_dict(info.qos_profile))}'
                  for info, offered, requested in pairs
                  if qos_check_compatible(offered, requested)[0] == QoSCompatibility.ERROR]
        # The event can come before discovery has put the peer in this node's graph.
        text = (f'incompatible QoS on {topic} ({policy}, {count} so far): this {endpoint} '
                f'{verbs[0]} {own}; '
                + ('; '.join(remote) if remote else f'the {other_side} is not in the graph now'))
        self.events[(endpoint, topic)] = (text, count)
        return text, bool(remote)

    def diagnostic_status(self):
        """
        Return a WARN ``DiagnosticStatus`` ``<node>: QoS``, or ``None`` while there is none.

        It lists every endpoint that met an incompatible peer (peers as the graph holds them now).
        """
        if not self._raw:
            return None
        for endpoint, topic in list(self._raw):
            text, _ = self._describe(endpoint, topic)
            if (endpoint, topic) in self._unlogged:
                # Discovery had not shown the peer at the event: log now, peer or not.
                self._log(endpoint, topic, self._raw[(endpoint, topic)][1], text)
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
        status = DiagnosticStatus(name=f'{self._node_name}: QoS', level=DiagnosticStatus.WARN)
        topics = sorted({topic for _, topic in self.events})
        status.message = f'incompatible QoS on {", ".join(topics)}'
        status.values = [KeyValue(key=f'{endpoint} {topic}', value=text)
                         for (endpoint, topic), (text, _) in self.events.items()]
        return status
