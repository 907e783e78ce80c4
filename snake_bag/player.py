"""
``snake bag play``: publishes a bag's recorded bytes with the recorded timing.

Usage::

    snake bag play BAG [--rate R] [--loop] [--topics T ...] [--exclude T ...]
                       [--remap /old:=/new ...] [--start-offset S] [--duration D]
                       [--clock [HZ]] [--wait-for-subscribers S] [--delay S] [--progress]

Timing: message ``k`` is published at wall time ``w0 + (t_k - t0) / rate`` where ``t_k`` is its
log (receive) time, ``t0`` the bag time where playback (re)started and ``w0`` the wall time of
that start (re-anchored on resume and on every loop), so delays never accumulate.  Waiting is a
sleep up to ``SPIN_WINDOW`` before the target and a short spin after it.

QoS: each topic is offered what its recorded publishers offered when they agreed (rosbag2's
``adapt_offer_to_recorded_offers``), with a depth of one second of the topic's recorded rate.
``--clock [HZ]`` publishes ``rosgraph_msgs/Clock`` (contract topic ``clock``) with the bag
time, so nodes with ``use_sim_time`` follow the bag.  Pause/resume: the space key (when stdin is
a terminal) or the services ``~/pause``, ``~/resume``, ``~/toggle_paused`` (std_srvs/Trigger).

This module imports no rclpy (the ``snake`` command imports it for its options): the scheduling
(:class:`Timeline`, :func:`parse_remaps`, :func:`plan_playback`) is here; the ROS node that
publishes, and :func:`~snake_bag.player_node.run_player` that starts it, are in
:mod:`snake_bag.player_node`.
"""
from dataclasses import dataclass
import math
import os
import queue
import sys
import threading
import time

from snake_bag.errors import PlaybackError

#: How long before a message's wall time the player stops sleeping and spins [s] (a sleep can
#: overshoot by a tenth of a millisecond).
SPIN_WINDOW = 0.0003
#: ``--clock`` without a rate [Hz]
DEFAULT_CLOCK_HZ = 40.0


def parse_remaps(items):
    """``['/a:=/b', ...]`` -> ``{'/a': '/b'}``; :class:`PlaybackError` names a bad entry."""
    remaps = {}
    for item in items or []:
        old, sep, new = item.partition(':=')
        if not sep or not old.startswith('/') or not new.startswith('/') or ' ' in item:
            raise PlaybackError(f'--remap {item!r} must be /old_topic:=/new_topic')
        remaps[old] = new
    return remaps


@dataclass
class PlaybackPlan:
    """What to play: bag topics -> published names, and the bag-time window [start, end)."""

    topics: dict          # bag topic -> TopicInfo
    output_names: dict    # bag topic -> published name
    start_ns: int
    end_ns: int           # exclusive
    rate: float


def plan_playback(reader, topics=None, exclude=None, remaps=None, start_offset=0.0,
                  duration=None, rate=1.0):
    """Return a :class:`PlaybackPlan` for an open :class:`snake_bag.reader.BagReader`."""
    if not (rate > 0 and math.isfinite(rate)):
        raise PlaybackError(f'--rate {rate} must be a positive number')
    if start_offset < 0:
        raise PlaybackError(f'--start-offset {start_offset} must be >= 0')
    if duration is not None and not duration > 0:
        raise PlaybackError(f'--duration {duration} must be > 0')
    known = reader.topics
    for name in list(topics or []) + list(exclude or []):
        if name not in known:
            raise PlaybackError(f'topic {name} is not in the bag (it has: {sorted(known)})')
    chosen = {name: info for name, info in known.items()
              if (not topics or name in topics) and name not in (exclude or [])}
    if not chosen:
        raise PlaybackError('no topic left to play after --topics/--exclude')
    remaps = remaps or {}
    for old in remaps:
        if old not in known:
            raise PlaybackError(f'--remap {old}:=... names a topic that is not in the bag')
    start = reader.start_ns + int(round(start_offset * 1e9))
    end = reader.end_ns + 1
    if duration is not None:
        end = min(end, start + int(round(duration * 1e9)))
    if start >= end:
        raise PlaybackError(f'--start-offset {start_offset} s is past the end of the bag '
                            f'({reader.duration_ns * 1e-9:.3f} s)')
    return PlaybackPlan(chosen, {name: remaps.get(name, name) for name in chosen}, start, end,
                        float(rate))


class Timeline:
    """Maps bag time [ns] to wall time [s] at ``rate``, with pause/resume (no accumulation)."""

    def __init__(self, rate, clock=time.monotonic):
        self.rate = float(rate)
        self._clock = clock
        self._bag_anchor = None
        self._wall_anchor = None
        self.paused = False
        self._paused_bag_time = None

    def start(self, bag_ns):
        self._bag_anchor = int(bag_ns)
        self._wall_anchor = self._clock()

    def wall_time_of(self, bag_ns):
        return self._wall_anchor + (bag_ns - self._bag_anchor) * 1e-9 / self.rate

    def bag_time_now(self):
        if self.paused:
            return self._paused_bag_time
        return self._bag_anchor + int((self._clock() - self._wall_anchor) * self.rate * 1e9)

    def pause(self):
        if not self.paused:
            self._paused_bag_time = self.bag_time_now()
            self.paused = True

    def resume(self):
        if self.paused:
            self.paused = False
            self.start(self._paused_bag_time)

    def toggle(self):
        self.resume() if self.paused else self.pause()


def progress_line(bag_ns, plan, rate, paused, width=30):
    span = max(1, plan.end_ns - plan.start_ns)
    fraction = min(1.0, max(0.0, (bag_ns - plan.start_ns) / span))
    filled = int(round(fraction * width))
    return (f'\r[{"#" * filled}{"-" * (width - filled)}] {(bag_ns - plan.start_ns) * 1e-9:7.2f}'
            f' / {span * 1e-9:.2f} s  x{rate:g}  {"Paused " if paused else "Playing"}')


def feed_messages(reader, plan, out, stop, loop):
    """
    Put the plan's messages into the queue ``out``.

    Then ``('end',)`` (``('loop',)`` before each repetition with ``loop``; ``('error', text)`` if
    the bag cannot be read); returns early once ``stop`` is set.  Runs in a thread of its own.
    """
    from snake_bag.errors import BagError

    def put(item):
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False
    try:
        while True:
            for message in reader.messages(list(plan.topics), plan.start_ns, plan.end_ns):
                if not put(message):
                    return
            if not loop:
                break
            if not put(('loop',)):
                return
        put(('end',))
    except BagError as error:
        put(('error', str(error)))


class KeyReader:
    """Space toggles pause (terminal in cbreak mode, restored on close)."""

    def __init__(self, timeline):
        import termios
        import tty
        self._fd = sys.stdin.fileno()
        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)
        self._timeline = timeline
        self._closed = False
        threading.Thread(target=self._run, daemon=True).start()

    def _run(self):
        import select
        while not self._closed:
            ready, _, _ = select.select([self._fd], [], [], 0.1)
            if ready and os.read(self._fd, 1) == b' ':
                self._timeline.toggle()

    def close(self):
        import termios
        self._closed = True
        termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)


def add_arguments(parser):
    """Register the options of ``snake bag play`` on ``parser``; returns it."""
    parser.add_argument('bag', help='bag folder (with metadata.yaml) or a single .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, help='playback speed factor')
    parser.add_argument('--loop', action='store_true', help='play again from the start')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    parser.add_argument('--exclude', nargs='+', metavar='TOPIC', help='not these topics')
    parser.add_argument('--remap', nargs='+', metavar='OLD:=NEW', default=[],
                        help='publish topic OLD as NEW')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='start S seconds into the bag')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='play S seconds of bag time')
    parser.add_argument('--clock', type=float, nargs='?', const=DEFAULT_CLOCK_HZ, default=None,
                        metavar='HZ', help=f'publish /clock at HZ (default {DEFAULT_CLOCK_HZ:g})')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='wait up to S seconds until every topic has a subscriber')
    parser.add_argument('--delay', type=float, default=0.0, metavar='S',
                        help='wait S seconds before playing')
    parser.add_argument('--progress', action='store_true',
                        help='show the progress bar even when stderr is not a terminal')
    return parser
