"""
Driver of the snake's motor boards (ROBOTIS Dynamixel Protocol 2.0, X-series).

What runs on the real robot; the emulated boards are in :mod:`snake_sim.boards`.

Modules (all but ``bus``, ``driver_core`` and ``driver_node`` are pure: no rclpy, no SDK):

- :mod:`snake_driver.errors`        every error of the package, derived from ``DriverError``;
- :mod:`snake_driver.units`         ticks / LSB <-> rad, rad/s (X-series units);
- :mod:`snake_driver.control_table` X-series control-table addresses used here;
- :mod:`snake_driver.joint_table`   the driver's joint table (YAML), checked against a robot
  description;
- :mod:`snake_driver.command`       command validation, whole-vector scaling, position-limit
  stopping;
- :mod:`snake_driver.protocol`      the device side of Protocol 2.0 (CRC, byte stuffing, packets),
  written independently of ``dynamixel_sdk`` (the emulated boards speak it), so that the two
  sides check each other;
- :mod:`snake_driver.bus`           the host side over ``dynamixel_sdk`` (PortHandler,
  PacketHandler 2.0);
- :mod:`snake_driver.settings`      the driver's settings (node parameters) and their check;
- :mod:`snake_driver.driver_core`   one bus cycle, watchdogs, e-stop, reconnect (no rclpy);
- :mod:`snake_driver.diagnostics`   the ``diagnostics`` statuses from a core snapshot;
- :mod:`snake_driver.driver_node`   the ROS 2 node wiring parameters, topics, services to the core.

More (the SDK's quirks, run-time parameters): docs/driver.md.
"""
