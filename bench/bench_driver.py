"""
Benchmark of the motor bus: driver <-> emulator over a pty.

1. Bus cycles per second (one Sync Write of Goal Velocity and one (Fast) Sync Read of Present
   Velocity + Position, 8 motors): the driver's own cycle (DriverCore) flat out in this process
   against the wire-timed emulator in a child process, beside the wire limit of the same
   configuration (snake_driver.wire_budget) and the share of it reached: at 1 and 4 Mbps after the
   driver's set-up, with a 1 ms adapter latency timer, with plain Sync Read, and at factory
   settings (Return Delay Time 250, adapter latency timer 16 ms, Sync Read).
2. The round trip of a bare pty with a 4 Mbps cycle's bytes: the part of an emulated cycle that
   is neither wire nor driver.
3. Command-to-goal latency: a joint-velocity command published on the ROS topic (this process) ->
   driver node (child process, 200 Hz) -> Sync Write -> the emulator (this process) sees the new
   Goal Velocity.  Median and 99th percentile.

8 motors = a 9-link robot without passive joints (the paper's robots have 6 and 7 joints), written
to a temporary directory together with its joint table.

Prints ``name: value unit`` lines on stdout; progress on stderr.
"""
import os
import random
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
VENV = os.path.dirname(os.path.dirname(sys.executable))
os.environ.setdefault('AMENT_PREFIX_PATH', VENV)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))

MOTORS = 8
THROUGHPUT_SECONDS = 3.0
LATENCY_SAMPLES = 300
#: the driver node's cycle rate while the command-to-goal latency is measured [Hz]
LATENCY_RATE = 200.0


def progress(message):
    print(message, file=sys.stderr, flush=True)


def write_eight_motor_robot(directory):
    links = MOTORS + 1
    robot = os.path.join(directory, 'nine_link.yaml')
    with open(robot, 'w', encoding='utf-8') as stream:
        stream.write('robot:\n  name: nine_link\n  links: %d\n  half_link_length: 0.0335\n'
                     '  wheeled_links: [2, 4, 5, 6, 7, 8, 9]\n  passive_joints: []\n' % links)
    table = os.path.join(directory, 'nine_link_joints.yaml')
    with open(table, 'w', encoding='utf-8') as stream:
        stream.write('driver_joints:\n  robot: nine_link.yaml\n  model_number: 1020\n  joints:\n')
        for joint in range(1, links):
            stream.write(f'    - {{name: joint_{joint}, id: {joint}, mode: active, '
                         f'velocity_limit: 4.0, position_limits: [-3.0, 3.0]}}\n')
    return table


def wait_for(predicate, timeout, what):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out waiting for {what}')
        time.sleep(0.005)


#: the bus configurations timed: (figure suffix, baud rate, the servos' Return Delay Time, the
#: emulated adapter's latency timer [s], Fast Sync Read, the driver's set-up kept)
CONFIGURATIONS = (
    ('1mbps', 1_000_000, 250, 0.0, True, True),
    ('4mbps', 4_000_000, 250, 0.0, True, True),
    ('1mbps_timer_1ms', 1_000_000, 250, 0.001, True, True),
    ('1mbps_sync_read', 1_000_000, 250, 0.0, False, True),
    ('1mbps_factory', 1_000_000, 250, 0.016, False, False),
)


def factory_bus(keep_setup):
    """Return a bus class: the driver's own, or one that puts Return Delay Time back to 250."""
    from snake_driver import control_table as ct
    from snake_driver.bus import DynamixelBus

    if keep_setup:
        return DynamixelBus

    class FactoryBus(DynamixelBus):
        """What a driver without the set-up gets: the servos' factory Return Delay Time."""

        def configure(self, watchdog_units):
            report = super().configure(watchdog_units)
            self.set_torque(False)
            for motor_id in self.table.motor_ids:
                self.write(motor_id, ct.RETURN_DELAY_TIME, ct.FACTORY_RETURN_DELAY)
            self.set_torque(True)
            self._return_delay = ct.FACTORY_RETURN_DELAY * ct.RETURN_DELAY_UNIT_S
            return report

    return FactoryBus


def throughput(table_path, directory, name, baud, return_delay, latency_timer, fast, keep_setup):
    """
    Return ``(cycles/s, wire limit)``: the driver's own cycle flat out on the wire-timed emulator.

    The emulator (a child process: the other core) starts with the servos at factory Return
    Delay Time; the driver's set-up (:meth:`DynamixelBus.configure`) sets it to 0 unless
    ``keep_setup`` is false.  The limit is :func:`snake_driver.wire_budget.cycle_budget` of the
    same configuration.
    """
    import threading
    from snake_driver.driver_core import DriverCore
    from snake_driver.joint_table import load_joint_table
    from snake_driver.settings import DriverSettings, MAX_CYCLE_RATE
    from snake_driver.wire_budget import cycle_budget
    link = os.path.join(directory, f'bench_bus_{name}')
    emulator = subprocess.Popen(
        [sys.executable, '-m', 'snake_sim.boards.cli', '--joint-table', table_path, '--link',
         link, '--baud', str(baud), '--return-delay', str(return_delay),
         '--latency-timer', str(latency_timer), '--rate', '500'],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        emulator.stdout.readline()   # "port: ..." once the pty is up
        table = load_joint_table(table_path)
        settings = DriverSettings(port=link, baud_rate=baud, cycle_rate=10.0,
                                  latency_timer_ms=max(1.0, 1000.0 * latency_timer),
                                  fast_sync_read=fast, state_timeout=0.5,
                                  command_timeout=1.0, bus_watchdog_timeout=1.0)
        core = DriverCore(table, settings, bus_factory=factory_bus(keep_setup))
        core.cycle()
        if not core.connected:
            raise RuntimeError(f'{name}: the driver did not connect: {core.snapshot()}')
        core.cycle_rate = MAX_CYCLE_RATE   # flat out: no wait between cycles
        core.submit_command(list(table.active_names), [0.1] * len(table.active))
        stop = threading.Event()
        thread = threading.Thread(target=core.run, args=(stop,))
        thread.start()
        time.sleep(0.5)                    # warm-up, then a measured window
        reads, start = core.counts['reads_ok'], time.perf_counter()
        time.sleep(THROUGHPUT_SECONDS)
        reads, elapsed = core.counts['reads_ok'] - reads, time.perf_counter() - start
        mode = core.snapshot()['read_mode']
        stop.set()
        thread.join(10)
        failed = core.counts['reads'] - core.counts['reads_ok']
        progress(f'{name}: {reads} good cycles in {elapsed:.2f} s, {failed} failed reads, '
                 f'{mode}')
        limit = cycle_budget(baud, MOTORS, MOTORS, return_delay_units=0 if keep_setup
                             else return_delay, latency_timer=latency_timer,
                             fast_sync_read=fast).max_rate
        return reads / elapsed, limit
    finally:
        emulator.terminate()
        emulator.wait(10)


def pty_round_trip(samples=2000):
    """
    Return the median time [s] of a 76-byte write and a 104-byte answer over a bare pty.

    The sizes of a 4 Mbps cycle (Sync Write + Fast Sync Read out, the combined status back),
    between this process and a child that answers at once: what the emulated bus costs per cycle
    on top of the wire, which a real serial line does not.
    """
    import select
    import statistics
    import tty
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    child = os.fork()
    if child == 0:   # the answering end: no Python imports, no threads
        os.close(slave)
        got = 0
        while True:
            select.select([master], [], [])
            data = os.read(master, 4096)
            if data.endswith(b'q'):
                os._exit(0)
            got += len(data)
            if got >= 76:
                got -= 76
                os.write(master, b'y' * 104)
    os.close(master)
    times = []
    try:
        for _ in range(samples):
            start = time.perf_counter()
            os.write(slave, b'x' * 76)
            got = 0
            while got < 104:
                select.select([slave], [], [], 1.0)
                got += len(os.read(slave, 4096))
            times.append(time.perf_counter() - start)
    finally:
        os.write(slave, b'q')
        os.waitpid(child, 0)
        os.close(slave)
    return statistics.median(times)


def latency(table_path, directory):
    from msg_schemas.contract import TOPICS
    import numpy as np
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from snake_driver import units
    from snake_driver.joint_table import load_joint_table
    from snake_sim.boards.emulator import MotorBoardEmulator

    table = load_joint_table(table_path)
    link = os.path.join(directory, 'latency_bus')
    emulator = MotorBoardEmulator(table, link_path=link).start().start_physics(500.0)
    pending, delays = {}, []

    warm_up_raw = -101        # outside the measured values (magnitudes 1..100)
    warmed_up = []

    def on_goal(now, motor_id, value):
        # runs in the emulator's serial thread: the first Sync Write carrying a published value
        if motor_id == 1:
            if value == warm_up_raw:
                warmed_up.append(now)
            published_at = pending.pop(value, None)
            if published_at is not None:
                delays.append(now - published_at)

    emulator.goal_listeners.append(on_goal)
    log = open(os.path.join(directory, 'driver.log'), 'wb')
    driver = subprocess.Popen(
        [sys.executable, '-m', 'snake_driver.driver_node', '--ros-args',
         '-p', f'port:={link}', '-p', f'joint_table:={table_path}',
         '-p', 'latency_timer_ms:=4.0', '-p', f'cycle_rate:={LATENCY_RATE}'],
        stdout=log, stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED='1'))
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_driver_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    joint_state = TOPICS['joint_velocity_command'].message_class()
    publisher = node.create_publisher(joint_state, TOPICS['joint_velocity_command'].name,
                                      TOPICS['joint_velocity_command'].qos_profile())
    names = list(table.active_names)
    try:
        wait_for(lambda: publisher.get_subscription_count() >= 1
                 and emulator.torque_enabled().all(), 60, 'the driver node')
        # Our publisher sees the driver's subscription before the driver's side has matched our
        # publisher; what is published meanwhile never arrives (measured: the first ~5
        # commands).  Measure from the first command that reaches a goal on.
        deadline = time.monotonic() + 30.0
        while not warmed_up:
            if time.monotonic() > deadline:
                raise RuntimeError('no command reached the motors within 30 s')
            message = joint_state()
            message.name = names
            message.velocity = ([units.raw_to_joint_velocity(warm_up_raw)]
                                + [0.0] * (len(names) - 1))
            publisher.publish(message)
            end = time.monotonic() + 0.02
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.002)
        progress('latency: driver up and receiving, publishing commands')
        for sample in range(LATENCY_SAMPLES):
            # successive goals of motor 1 differ; alternating signs keep the joint near zero
            raw = (1 + sample % 100) * (1 if sample % 2 else -1)
            message = joint_state()
            message.name = names
            message.velocity = [units.raw_to_joint_velocity(raw)] + [0.0] * (len(names) - 1)
            pending[raw] = time.monotonic()
            publisher.publish(message)
            deadline = time.monotonic() + 0.02
            while time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.002)
        delays = np.array(delays) * 1000.0
        progress(f'latency: {len(delays)} of {LATENCY_SAMPLES} commands seen by the emulator')
        return float(np.median(delays)), float(np.percentile(delays, 99)), len(delays)
    finally:
        driver.terminate()
        driver.wait(15)
        log.close()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
        emulator.stop()


def main():
    figures = []
    with tempfile.TemporaryDirectory(prefix='bench_driver_') as directory:
        table_path = write_eight_motor_robot(directory)
        for name, *configuration in CONFIGURATIONS:
            figures.append((name, *throughput(table_path, directory, name, *configuration)))
        median, p99, seen = latency(table_path, directory)
        round_trip = pty_round_trip()
    for name, rate, limit in figures:
        print(f'driver_cycles_per_s_8_motors_{name}: {rate:.0f} cycles/s')
        print(f'driver_wire_limit_8_motors_{name}: {limit:.0f} cycles/s')
        print(f'driver_share_of_wire_limit_{name}: {100 * rate / limit:.1f} %')
        # The pty's floor: a cycle cannot take less than its wire time plus one bare pty round
        # trip with its bytes (a real serial line has no such cost; docs/driver.md).
        floor = 1.0 / (1.0 / limit + round_trip)
        print(f'driver_pty_floor_8_motors_{name}: {floor:.0f} cycles/s')
        print(f'driver_share_of_pty_floor_{name}: {100 * rate / floor:.1f} %')
    print(f'pty_round_trip_76_then_104_bytes: {round_trip * 1e6:.0f} us (median; no wire)')
    print(f'driver_command_to_goal_latency_median: {median:.2f} ms')
    print(f'driver_command_to_goal_latency_p99: {p99:.2f} ms')
    print(f'driver_command_to_goal_latency_p99_cycles: {p99 / (1000 / LATENCY_RATE):.2f} cycles '
          f'(at {LATENCY_RATE:g} Hz)')
    print(f'driver_commands_reaching_the_motors: {seen} of {LATENCY_SAMPLES} commands')
    return 0


if __name__ == '__main__':
    sys.exit(main())
