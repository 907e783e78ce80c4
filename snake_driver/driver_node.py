r"""
ROS 2 driver node of the motor boards.

Wires parameters, topics, services and a bus thread to
:class:`snake_driver.driver_core.DriverCore`.

Topics (``msg_schemas.contract``): publishes ``joint_states`` (every joint, rad and rad/s, stamped
just before the Sync Read that produced it) and ``diagnostics`` (1 Hz); subscribes to
``joint_velocity_command`` (active joints, name + velocity).  Services (``std_srvs/srv/Trigger``):
``~/estop`` (zero and torque off, latched), ``~/reset_estop``, and ``~/clear_hardware_errors``
(after a motor's hardware error every motor is stopped, torque off, until this reboots the
motors in error).

Parameters (see ``config/driver/driver_params.yaml``): ``port``, ``baud_rate``, ``cycle_rate``,
``lower_cycle_rate``, ``fast_sync_read``, ``joint_table``, ``bus_watchdog_timeout``,
``latency_timer_ms`` are fixed while the node runs; ``command_timeout`` and ``state_timeout`` may
be changed at run time.  A ``cycle_rate`` above what the bus carries is refused at start, naming
the figures (:mod:`snake_driver.wire_budget`).

Run::

    python -m snake_driver.driver_node --ros-args --params-file config/driver/driver_params.yaml \
        -p port:=/dev/ttyUSB0

The bus runs in its own thread (blocking serial I/O at ``cycle_rate``); the executor thread only
handles commands, services and diagnostics.  SIGINT/SIGTERM: zero velocity, torque off, exit 0.
"""
import sys
import threading

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from msg_schemas.contract import TOPICS
from msg_schemas.errors import JointStateCdrError
from msg_schemas.joint_state_cdr import JointStateReader
from msg_schemas.qos_events import IncompatibleQosReporter
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from snake_common.config import resolve_config
from snake_common.node_runtime import run_node
from snake_common.parameters import diagnostic_level, parameter_descriptor, status_name_prefix
from snake_driver.diagnostics import driver_statuses
from snake_driver.driver_core import DriverCore
from snake_driver.errors import DriverError, SettingsError
from snake_driver.joint_table import load_joint_table
from snake_driver.settings import (DriverSettings, MAX_CYCLE_RATE, RUNTIME_SETTINGS,
                                   SUPPORTED_BAUD_RATES)
from std_srvs.srv import Trigger

NODE_NAME = 'driver_node'
#: how long ~/clear_hardware_errors waits for the bus thread [s] (a reboot takes up to 2 s)
CLEAR_WAIT_S = 10.0


class DriverNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        declare = self.declare_parameter
        declare('port', '/dev/ttyUSB0', parameter_descriptor(
            'Serial device of the Dynamixel bus (e.g. a U2D2, or the emulator pty).',
            read_only=True))
        declare('baud_rate', 1000000, parameter_descriptor(
            f'Bus baud rate; one of {list(SUPPORTED_BAUD_RATES)}.', 'integer', 9600, 4000000,
            read_only=True))
        declare('cycle_rate', 200.0, parameter_descriptor(
            'Bus cycles per second [Hz] (one Sync Write + one (Fast) Sync Read each); refused '
            'when above what the bus carries (the wire budget), unless lower_cycle_rate.',
            'double', 1.0, MAX_CYCLE_RATE, read_only=True))
        declare('lower_cycle_rate', False, parameter_descriptor(
            'Lower a cycle_rate the bus cannot carry to 90 % of its wire limit instead of '
            'refusing it.', read_only=True))
        declare('fast_sync_read', True, parameter_descriptor(
            'Read with Fast Sync Read (0x8A, one combined status) when the firmware of every '
            'servo has it; falls back to Sync Read by itself.', read_only=True))
        declare('joint_table', 'seven_link_joints.yaml', parameter_descriptor(
            'Joint table YAML: a name in config/driver (seven_link_joints), or a path (absolute, '
            'or relative to the current directory); snake_common.config.resolve_config.',
            read_only=True))
        declare('command_timeout', 0.1, parameter_descriptor(
            'Zero velocity when no valid command arrived for this long [s].', 'double',
            0.001, 10.0))
        declare('state_timeout', 0.05, parameter_descriptor(
            'Zero velocity when no good Sync Read for this long [s].', 'double', 0.001, 1.0))
        declare('bus_watchdog_timeout', 0.1, parameter_descriptor(
            'Servo Bus Watchdog (register 98) time [s], multiple of 0.02, '
            '0.02..2.54: the motors stop by themselves if the driver goes silent.', 'double',
            0.02, 2.54, read_only=True))
        declare('latency_timer_ms', 16.0, parameter_descriptor(
            'USB-serial latency assumed in status timeouts [ms] on a port whose adapter shows '
            'no latency_timer in sysfs (an FTDI port: its own value is read and used).',
            'double',
            0.0, 100.0, read_only=True))
        declare('diagnostics_period', 1.0, parameter_descriptor(
            'Diagnostics publication period [s].', 'double', 0.05, 60.0, read_only=True))

        get = self.get_parameter
        table_path = resolve_config(get('joint_table').value, 'driver', field='joint_table')
        self.joint_table = load_joint_table(table_path)   # JointTableError names field and value
        settings = DriverSettings(
            port=get('port').value, baud_rate=get('baud_rate').value,
            cycle_rate=get('cycle_rate').value, command_timeout=get('command_timeout').value,
            bus_watchdog_timeout=get('bus_watchdog_timeout').value,
            latency_timer_ms=get('latency_timer_ms').value,
            state_timeout=get('state_timeout').value,
            fast_sync_read=get('fast_sync_read').value,
            lower_cycle_rate=get('lower_cycle_rate').value).validate()   # SettingsError names it
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._joint_state_class = TOPICS['joint_states'].message_class()
        self._diagnostic_array_class = TOPICS['diagnostics'].message_class()
        self._state_publisher = self.create_publisher(
            self._joint_state_class, TOPICS['joint_states'].relative_name,
            TOPICS['joint_states'].qos_profile())
        self._diagnostics_publisher = self.create_publisher(
            self._diagnostic_array_class, TOPICS['diagnostics'].relative_name,
            TOPICS['diagnostics'].qos_profile())
        self.core = DriverCore(self.joint_table, settings, stamp=self.get_clock().now,
                               publish_state=self._publish_state, log=self._log)
        # Commands stay reliable (the contract's subscription QoS); a commanding publisher whose
        # QoS does not match (e.g. best effort) goes to the log and the diagnostics.
        self.qos_events = IncompatibleQosReporter(self, status_name_prefix(self))
        command = TOPICS['joint_velocity_command']
        command_qos = command.subscription_qos_profile()
        # Commands (100 Hz and one per pose) as CDR bytes, read by joint_state_cdr: rclpy's own
        # conversion per message costs more than the driver's use of it (docs/budget.md).
        self._command_reader = JointStateReader()
        self._command_subscription = self.create_subscription(
            command.message_class(), command.relative_name, self._on_command_bytes,
            command_qos, event_callbacks=self.qos_events.subscription_callbacks(
                self.resolve_topic_name(command.relative_name), command_qos), raw=True)
        self._estop_service = self.create_service(Trigger, '~/estop', self._on_estop)
        self._reset_service = self.create_service(Trigger, '~/reset_estop', self._on_reset)
        self._clear_service = self.create_service(Trigger, '~/clear_hardware_errors',
                                                  self._on_clear_hardware_errors)
        self._diagnostics_timer = self.create_timer(get('diagnostics_period').value,
                                                    self._publish_diagnostics)
        self._stop = threading.Event()
        self._bus_thread = None
        self.get_logger().info(
            f'driver for {len(self.joint_table.joints)} joints of robot '
            f'{self.joint_table.robot.name!r} ({table_path}) on {settings.port!r} at '
            f'{settings.baud_rate} baud, {self.core.cycle_rate:g} Hz')
        if self.core.cycle_rate_note:
            self.get_logger().warning(self.core.cycle_rate_note)

    # -- bus thread -------------------------------------------------------------------------------
    def on_start(self):
        self.start_bus()

    def on_shutdown(self):
        self.stop_bus()

    def start_bus(self):
        self._bus_thread = threading.Thread(target=self.core.run, args=(self._stop,),
                                            name='motor-bus', daemon=True)
        self._bus_thread.start()

    def stop_bus(self, timeout=3.0):
        """Stop cycling; the bus thread commands zero and turns torque off before it ends."""
        self._stop.set()
        if self._bus_thread is not None:
            self._bus_thread.join(timeout)

    # -- callbacks --------------------------------------------------------------------------------
    def _log(self, level, message):
        # One call per severity: rclpy refuses two severities from the same call site.
        logger = self.get_logger()
        if level == 'error':
            logger.error(message)
        elif level == 'warn':
            logger.warning(message)
        else:
            logger.info(message)

    def _publish_state(self, sample):
        message = self._joint_state_class()
        message.header.stamp = sample.stamp.to_msg()
        message.name = list(sample.names)
        message.position = list(sample.positions)
        message.velocity = list(sample.velocities)
        self._state_publisher.publish(message)

    def _on_command_bytes(self, data):
        try:
            command = self._command_reader.decode(data)
        except JointStateCdrError as error:
            reason = self.core.reject_command(str(error))      # zero, counted, as any refusal
        else:
            reason = self.core.submit_command(
                command.names, command.velocities, command.positions, command.efforts,
                stamp_age=(command.stamp, self.get_clock().now().nanoseconds * 1e-9))
        if reason is not None:
            self.get_logger().warning(
                f'rejected joint velocity command on '
                f'{self.resolve_topic_name(TOPICS["joint_velocity_command"].relative_name)}: '
                f'{reason}; commanding zero velocity', throttle_duration_sec=1.0)

    def _on_estop(self, request, response):
        self.core.request_estop('e-stop service')
        applied = self.core.wait_estop_applied(1.0)
        response.success = True
        response.message = ('e-stop latched: zero velocity, torque off' if applied else
                            'e-stop latched: zero velocity; bus not reachable, torque state '
                            'unconfirmed')
        self.get_logger().warning(f'{response.message} (call ~/reset_estop to release)')
        return response

    def _on_reset(self, request, response):
        response.message = self.core.reset_estop()
        response.success = True
        self.get_logger().info(response.message)
        return response

    def _on_clear_hardware_errors(self, request, response):
        request = self.core.request_clear_hardware_errors()
        result = self.core.wait_cleared(request, CLEAR_WAIT_S)
        response.success = result is not None and not self.core.hardware_fault
        response.message = result if result is not None else (
            f'the bus thread has not done it within {CLEAR_WAIT_S:g} s (not connected, or still '
            f'rebooting motors): it goes on; the log and the diagnostics will say the outcome')
        self.get_logger().info(f'clear_hardware_errors: {response.message}')
        return response

    def _on_set_parameters(self, parameters):
        """
        Accept run-time changes of :data:`RUNTIME_SETTINGS` that keep the settings valid.

        Reject anything else with the reason (read-only parameters are refused by rclpy).
        """
        changes = {p.name: p.value for p in parameters if p.name in RUNTIME_SETTINGS}
        try:
            self.core.settings.with_changes(**changes)
        except SettingsError as error:
            return SetParametersResult(successful=False, reason=str(error))
        for name, value in changes.items():
            setattr(self.core.settings, name, value)   # one attribute each: safe across threads
        return SetParametersResult(successful=True)

    def _publish_diagnostics(self):
        array = self._diagnostic_array_class()
        array.header.stamp = self.get_clock().now().to_msg()
        for status in driver_statuses(self.core.snapshot(), self.joint_table,
                                      status_name_prefix(self)):
            array.status.append(DiagnosticStatus(
                level=diagnostic_level(status.level), name=status.name, message=status.message,
                hardware_id=status.hardware_id,
                values=[KeyValue(key=key, value=value) for key, value in status.values.items()]))
        qos_status = self.qos_events.diagnostic_status()
        if qos_status is not None:
            array.status.append(qos_status)
        self._diagnostics_publisher.publish(array)


def main(argv=None):
    # ValueError: a config file that cannot be found (snake_common.config.ConfigError)
    return run_node(DriverNode, NODE_NAME, __doc__, argv, startup_errors=(DriverError, ValueError))


if __name__ == '__main__':
    sys.exit(main())
