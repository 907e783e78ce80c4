"""``snake bag play``: publishes a bag's recorded bytes with the recorded timing.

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

The scheduling logic (:class:`Timeline`, :func:`parse_remaps`, :func:`plan_playback`) imports
no rclpy.
"""
from dataclasses import dataclass
import math
import os
import queue
import sys
import threading
import time

from msg_schemas.contract import message_class
from snake_bag import rosbag2_format as fmt
from snake_bag.errors import PlaybackError

SPIN_WINDOW = 0.0003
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
    """A :class:`PlaybackPlan` for an open :class:`snake_bag.reader.BagReader`."""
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


def _qos_for(info):
    """What the player offers on a topic: rosbag2's adapted offer, a second of history."""
    from msg_schemas.qos import depth_for_rate, profile_from_dict
    offer = dict(fmt.adapt_offer_to_recorded_offers(info.offered_qos_profiles))
    offer['depth'] = depth_for_rate(info.rate_hz, 1.0)
    return profile_from_dict(offer)


def _reader_thread(reader, plan, out, stop, loop):
    """Feeds (BagMessage | ('loop',) | ('end',) | ('error', text)) into ``out``."""
    from snake_bag.errors import BagError
    try:
        while True:
            for message in reader.messages(list(plan.topics), plan.start_ns, plan.end_ns):
                while not stop.is_set():
                    try:
                        out.put(message, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            if not loop:
                break
            out.put(('loop',))
        out.put(('end',))
    except BagError as error:
        out.put(('error', str(error)))


def run_player(args):
    """Play per the parsed ``args`` (see :func:`add_arguments`); returns the exit code."""
    from snake_bag.reader import BagReader
    from snake_bag.errors import BagError
    try:
        if args.clock is not None and not (args.clock > 0 and math.isfinite(args.clock)):
            raise PlaybackError(f'--clock {args.clock} must be a positive rate [Hz]')
        remaps = parse_remaps(args.remap)
        reader = BagReader(args.bag)
    except (BagError, PlaybackError) as error:
        print(f'snake bag play: error: {error}', file=sys.stderr)
        return 2
    with reader:
        try:
            plan = plan_playback(reader, args.topics, args.exclude, remaps, args.start_offset,
                                 args.duration, args.rate)
            for name, info in plan.topics.items():
                if info.serialization_format != fmt.MESSAGE_ENCODING:
                    raise PlaybackError(f'topic {name} is {info.serialization_format!r}, only '
                                        'cdr can be published')
        except PlaybackError as error:
            print(f'snake bag play: error: {error}', file=sys.stderr)
            return 2
        return _play(reader, plan, args)


def _play(reader, plan, args):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    import signal

    # args=[...]: rcl must not read our own --remap old:=new arguments as ROS remaps
    rclpy.init(args=['snake_bag_player'], signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    node = rclpy.create_node('player')
    timeline = Timeline(plan.rate)
    executor = SingleThreadedExecutor()
    spinner = None
    keys = None
    try:
        publishers = {}
        for name, info in plan.topics.items():
            try:
                cls = message_class(info.type_name)
            except LookupError:
                print(f'snake bag play: warning: type {info.type_name} of {name} is not '
                      'installed here; not playing it', file=sys.stderr)
                continue
            publishers[name] = node.create_publisher(cls, plan.output_names[name],
                                                     _qos_for(info))
        if not publishers:
            print('snake bag play: error: none of the selected topics can be published',
                  file=sys.stderr)
            return 2
        clock_pub = None
        if args.clock is not None:
            from msg_schemas.contract import TOPICS
            from rosgraph_msgs.msg import Clock
            clock_pub = node.create_publisher(Clock, TOPICS['clock'].name,
                                              TOPICS['clock'].qos_profile())
        _add_pause_services(node, timeline)
        executor.add_node(node)
        spinner = threading.Thread(target=_spin, args=(executor, stop), daemon=True)
        spinner.start()
        if args.wait_for_subscribers:
            deadline = time.monotonic() + args.wait_for_subscribers
            waiting = list(publishers.values()) + ([clock_pub] if clock_pub else [])
            while (not stop.is_set() and time.monotonic() < deadline
                   and any(p.get_subscription_count() == 0 for p in waiting)):
                time.sleep(0.01)
        if args.delay:
            stop.wait(args.delay)
        if sys.stdin is not None and sys.stdin.isatty():
            keys = _KeyReader(timeline)
        return _play_loop(reader, plan, args, publishers, clock_pub, timeline, stop)
    finally:
        stop.set()
        if keys is not None:
            keys.close()
        if spinner is not None:
            spinner.join(1.0)
        executor.shutdown(0.5)
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def _spin(executor, stop):
    while not stop.is_set():
        try:
            executor.spin_once(timeout_sec=0.05)
        except Exception:  # shutting down
            return


def _add_pause_services(node, timeline):
    from std_srvs.srv import Trigger

    def handler(action):
        def callback(_request, response):
            action()
            response.success = True
            response.message = 'paused' if timeline.paused else 'playing'
            return response
        return callback

    node.create_service(Trigger, '~/pause', handler(timeline.pause))
    node.create_service(Trigger, '~/resume', handler(timeline.resume))
    node.create_service(Trigger, '~/toggle_paused', handler(timeline.toggle))


class _KeyReader:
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


def _wait_until(target, timeline, stop, tick):
    """Sleep/spin until wall ``target``; run ``tick()`` meanwhile; False if stopped/paused."""
    while not stop.is_set():
        if timeline.paused:
            return False
        remaining = target - time.monotonic()
        if remaining <= 0:
            return True
        next_tick = tick()
        wake = min(target, next_tick) if next_tick is not None else target
        remaining = wake - time.monotonic()
        if remaining > SPIN_WINDOW:
            time.sleep(min(remaining - SPIN_WINDOW, 0.05))
    return False


def _play_loop(reader, plan, args, publishers, clock_pub, timeline, stop):
    messages = queue.Queue(maxsize=2000)
    feeder = threading.Thread(target=_reader_thread,
                              args=(reader, plan, messages, stop, args.loop), daemon=True)
    feeder.start()
    show_progress = args.progress or sys.stderr.isatty()
    clock_period = 1.0 / args.clock if args.clock else None
    state = {'next_clock': time.monotonic(), 'next_progress': 0.0}

    def tick():
        now = time.monotonic()
        if clock_pub is not None and now >= state['next_clock']:
            _publish_clock(clock_pub, timeline.bag_time_now())
            state['next_clock'] = now + clock_period
        if show_progress and now >= state['next_progress']:
            sys.stderr.write(progress_line(timeline.bag_time_now(), plan, plan.rate,
                                           timeline.paused))
            sys.stderr.flush()
            state['next_progress'] = now + 0.1
        return state['next_clock'] if clock_pub is not None else None

    timeline.start(plan.start_ns)
    published = 0
    code = 0
    pending = None
    while not stop.is_set():
        if pending is None:
            try:
                pending = messages.get(timeout=0.05)
            except queue.Empty:
                tick()
                continue
        if isinstance(pending, tuple):
            if pending[0] == 'loop':
                timeline.start(plan.start_ns)
                pending = None
                continue
            if pending[0] == 'error':
                print(f'\nsnake bag play: error: {pending[1]}', file=sys.stderr)
                code = 1
            break
        if timeline.paused:
            tick()
            time.sleep(0.02)
            continue
        if not _wait_until(timeline.wall_time_of(pending.log_time_ns), timeline, stop, tick):
            continue
        publisher = publishers.get(pending.topic)
        if publisher is not None:
            publisher.publish(pending.data)
            published += 1
        pending = None
    if clock_pub is not None and code == 0 and not stop.is_set():
        _publish_clock(clock_pub, min(plan.end_ns - 1, timeline.bag_time_now()))
    stop.set()
    if show_progress:
        sys.stderr.write('\n')
    print(f'snake bag play: published {published} messages', file=sys.stderr)
    return code


def _publish_clock(publisher, bag_ns):
    from rosgraph_msgs.msg import Clock
    message = Clock()
    message.clock.sec = int(bag_ns // 1_000_000_000)
    message.clock.nanosec = int(bag_ns % 1_000_000_000)
    publisher.publish(message)


def add_arguments(parser):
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


def main(argv=None):
    import argparse
    parser = add_arguments(argparse.ArgumentParser(prog='snake bag play'))
    return run_player(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())
