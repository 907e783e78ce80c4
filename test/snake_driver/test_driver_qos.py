"""
The driver's command subscription reads its QoS from the contract.

It is reliable (commands are not a sensor stream); a best-effort commanding publisher never matches
it and is named, with both profiles, in the driver's diagnostics and log.  The driver is built
in-process without its bus thread: only the ROS side is under test.
"""
from test.support import RosTestNode, watch_diagnostics

from diagnostic_msgs.msg import DiagnosticStatus
from msg_schemas.contract import TOPICS
from rclpy.parameter import Parameter
from rclpy.qos import ReliabilityPolicy


def test_a_best_effort_command_publisher_is_reported_with_both_profiles():
    from snake_driver.driver_node import DriverNode
    command = TOPICS['joint_velocity_command']
    with RosTestNode('driver_qos_tester') as ros:
        driver = DriverNode(context=ros.context, parameter_overrides=[
            Parameter('diagnostics_period', value=0.1)])
        ros.executor.add_node(driver)
        offered = command.qos_profile()
        offered.reliability = ReliabilityPolicy.BEST_EFFORT
        ros.node.create_publisher(command.message_class(), command.name, offered)
        qos_status = watch_diagnostics(ros, 'driver_node: QoS')
        try:
            status = ros.spin_until(qos_status, 10, what='a QoS status in the diagnostics')
            logged = list(driver.qos_events.logged)
        finally:
            ros.executor.remove_node(driver)
            driver.destroy_node()
    assert status.level == DiagnosticStatus.WARN
    assert [kv.key for kv in status.values] == [f'subscription {command.name}']
    [text] = [kv.value for kv in status.values]
    assert f'incompatible QoS on {command.name} (RELIABILITY' in text
    assert 'this subscription requests reliable/volatile/keep_last 100' in text
    assert 'publisher /driver_qos_tester offers best_effort/volatile' in text
    assert text in logged
