"""
The ROS node of ``snake bag play``: publishes a plan's recorded bytes at their recorded times.

Started by :func:`run_player` through :func:`snake_common.node_runtime.run_node`;
the timing rule, the QoS offered and the pause controls are described in :mod:`snake_bag.player`.
Threads: the main thread runs :meth:`PlayerNode.spin_step` (wait for subscribers, ``--delay``,
then one message per step, sleeping at most 50 ms a step so that a signal is noticed); a feeder
thread reads the bag (:func:`snake_bag.player.feed_messages`); a spinner thread serves the
pause services; with a terminal, a key thread reads the space key.
"""
import math
import queue
import sys
import threading
import time

from msg_schemas.contract import message_class, TOPICS
from msg_schemas.qos import depth_for_rate, profile_from_dict
from rclpy.node import Node
from snake_bag import rosbag2_format as fmt
from snake_bag.errors import BagError, PlaybackError
from snake_bag.player import (
    feed_messages,
    KeyReader,
    parse_remaps,
    plan_playback,
    progress_line,
    SPIN_WINDOW,
    Timeline,
)
from snake_bag.reader import BagReader
from snake_common.node_runtime import run_node
from std_srvs.srv import Trigger

NODE_NAME = 'player'
#: Longest sleep of one step [s]: how late a signal, a pause or a subscriber is noticed.
MAX_STEP_SLEEP = 0.05


def offered_qos(info):
    """Return what the player offers on a topic: rosbag2's adapted offer, a second of history."""
    offer = dict(fmt.adapt_offer_to_recorded_offers(info.offered_qos_profiles))
    offer['depth'] = depth_for_rate(info.rate_hz, 1.0)
    return profile_from_dict(offer)


class PlayerNode(Node):
    """
    Publishes ``plan``.

    A :class:`snake_bag.player.PlaybackPlan` of the open ``reader``) with the parsed ``options`` of
    ``snake bag play``; hooks of ``run_node``: ``on_start``, ``spin_step``, ``finished``,
    ``on_shutdown``, ``exit_code`` (1 if the bag cannot be read.
    """

    def __init__(self, reader, plan, options):
        super().__init__(NODE_NAME)
        self.plan = plan
        self.options = options
        self.timeline = Timeline(plan.rate)
        self.topic_publishers = {}
        for name, info in plan.topics.items():
            try:
                cls = message_class(info.type_name)
            except LookupError:
                print(f'snake bag play: warning: type {info.type_name} of {name} is not '
                      'installed here; not playing it', file=sys.stderr)
                continue
            self.topic_publishers[name] = self.create_publisher(cls, plan.output_names[name],
                                                                offered_qos(info))
        if not self.topic_publishers:
            raise PlaybackError('none of the selected topics can be published')
        self.clock_publisher = None
        if options.clock is not None:
            clock = TOPICS['clock']
            self.clock_publisher = self.create_publisher(clock.message_class(), clock.name,
                                                         clock.qos_profile())
        for service, action in (('~/pause', self.timeline.pause),
                                ('~/resume', self.timeline.resume),
                                ('~/toggle_paused', self.timeline.toggle)):
            self.create_service(Trigger, service, self._trigger_callback(action))
        self.exit_code = 0
        self.published = 0
        self._stop_threads = threading.Event()
        self._messages = queue.Queue(maxsize=2000)
        self._feeder = threading.Thread(target=feed_messages, daemon=True, args=(
            reader, plan, self._messages, self._stop_threads, options.loop))
        self._spinner = threading.Thread(target=self._spin_services, daemon=True)
        self._keys = None
        self._show_progress = options.progress or sys.stderr.isatty()
        self._clock_period = 1.0 / options.clock if options.clock else None
        self._next_clock = 0.0
        self._next_progress = 0.0
        self._subscribers_deadline = None
        self._play_at = None
        self._playing = False
        self._pending = None
        self._end_reached = False

    def _trigger_callback(self, action):
        def callback(_request, response):
            action()
            response.success = True
            response.message = 'paused' if self.timeline.paused else 'playing'
            return response
        return callback

    def _spin_services(self):
        while not self._stop_threads.is_set():
            try:
                self.executor.spin_once(timeout_sec=MAX_STEP_SLEEP)
            except Exception:  # the context is shutting down
                return

    # -- hooks of snake_common.node_runtime.run_node ---------------------------------------------
    def on_start(self):
        self._spinner.start()
        self._subscribers_deadline = time.monotonic() + (self.options.wait_for_subscribers or 0.0)

    def finished(self):
        """Return the end of the plan (or an unreadable bag) was reached."""
        return self._end_reached

    def spin_step(self):
        """One step: waiting for subscribers, then for ``--delay``, then playing."""
        if self._play_at is None:
            waiting = list(self.topic_publishers.values()) + (
                [self.clock_publisher] if self.clock_publisher is not None else [])
            if (time.monotonic() < self._subscribers_deadline
                    and any(p.get_subscription_count() == 0 for p in waiting)):
                time.sleep(0.01)
                return
            self._play_at = time.monotonic() + (self.options.delay or 0.0)
        if not self._playing:
            remaining = self._play_at - time.monotonic()
            if remaining > 0:
                time.sleep(min(remaining, MAX_STEP_SLEEP))
                return
            self._start_playing()
        self._play_step()

    def on_shutdown(self):
        if self.clock_publisher is not None and self._end_reached and self.exit_code == 0:
            self._publish_clock(min(self.plan.end_ns - 1, self.timeline.bag_time_now()))
        self._stop_threads.set()
        if self._keys is not None:
            self._keys.close()
        for thread in (self._spinner, self._feeder):
            if thread.is_alive():
                thread.join(1.0)
        if self._playing and self._show_progress:
            sys.stderr.write('\n')
        print(f'snake bag play: published {self.published} messages', file=sys.stderr)

    # -- playing ----------------------------------------------------------------------------------
    def _start_playing(self):
        if sys.stdin is not None and sys.stdin.isatty():
            self._keys = KeyReader(self.timeline)
        self._feeder.start()
        self._next_clock = time.monotonic()
        self.timeline.start(self.plan.start_ns)
        self._playing = True

    def _play_step(self):
        """
        Take the next item, or wait (at most :data:`MAX_STEP_SLEEP`) until it is due.

        Or publish it.
        """
        if self._pending is None:
            try:
                self._pending = self._messages.get(timeout=MAX_STEP_SLEEP)
            except queue.Empty:
                self._tick()
                return
        pending = self._pending
        if isinstance(pending, tuple):
            self._pending = None
            if pending[0] == 'loop':
                self.timeline.start(self.plan.start_ns)
                return
            if pending[0] == 'error':
                print(f'\nsnake bag play: error: {pending[1]}', file=sys.stderr)
                self.exit_code = 1
            self._end_reached = True
            return
        if self.timeline.paused:
            self._tick()
            time.sleep(0.02)
            return
        if not self._due(self.timeline.wall_time_of(pending.log_time_ns)):
            return
        publisher = self.topic_publishers.get(pending.topic)
        if publisher is not None:
            publisher.publish(pending.data)
            self.published += 1
        self._pending = None

    def _due(self, target):
        """
        Return True at wall time ``target`` [s].

        Before it, run :meth:`_tick` and sleep towards the earlier of ``target`` and the next clock
        tick (spinning the last :data:`SPIN_WINDOW`).
        """
        if target - time.monotonic() <= 0:
            return True
        next_tick = self._tick()
        wake = min(target, next_tick) if next_tick is not None else target
        remaining = wake - time.monotonic()
        if remaining > SPIN_WINDOW:
            time.sleep(min(remaining - SPIN_WINDOW, MAX_STEP_SLEEP))
        return False

    def _tick(self):
        """Publish the clock and redraw the progress bar when due; returns the next clock time."""
        now = time.monotonic()
        if self.clock_publisher is not None and now >= self._next_clock:
            self._publish_clock(self.timeline.bag_time_now())
            self._next_clock = now + self._clock_period
        if self._show_progress and now >= self._next_progress:
            sys.stderr.write(progress_line(self.timeline.bag_time_now(), self.plan, self.plan.rate,
                                           self.timeline.paused))
            sys.stderr.flush()
            self._next_progress = now + 0.1
        return self._next_clock if self.clock_publisher is not None else None

    def _publish_clock(self, bag_ns):
        message = self.clock_publisher.msg_type()
        message.clock.sec = int(bag_ns // 1_000_000_000)
        message.clock.nanosec = int(bag_ns % 1_000_000_000)
        self.clock_publisher.publish(message)


def run_player(args):
    """
    Play per the parsed ``args`` (:func:`snake_bag.player.add_arguments`); returns the exit code.

    Exit codes: 0 at the end of the bag or after SIGINT/SIGTERM, 1 if the bag cannot be read
    while playing, 2 for a bad option or file (before ROS starts).
    """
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
        # argv=[]: the options are parsed; rcl must not read --remap old:=new as ROS remaps.
        # The classic executor: its thread serves the pause services and releases the GIL
        # while it waits, which the publishing thread's timing relies on.
        return run_node(lambda: PlayerNode(reader, plan, args), 'snake bag play', __doc__, [],
                        startup_errors=(PlaybackError,), executor_kind='single')
