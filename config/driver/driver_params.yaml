# Parameters of the driver node (python -m snake_driver.driver_node --ros-args --params-file <this>).
# Override the port on the command line: -p port:=/dev/serial/by-id/usb-FTDI_..., or the emulator's
# link printed by `snake emulator` (e.g. /tmp/snake_motor_bus).
/**:
  ros__parameters:
    port: /dev/ttyUSB0
    baud_rate: 1000000            # Dynamixel X-series Baud Rate (8) = 3
    cycle_rate: 200.0             # [Hz] one Sync Read + one Sync Write per cycle
    joint_table: seven_link_joints.yaml   # a name in config/driver, or a path (docs: README, "Names or paths")
    command_timeout: 0.1          # [s] no valid command for this long -> zero velocity
    state_timeout: 0.05           # [s] no good Sync Read for this long -> zero velocity
    bus_watchdog_timeout: 0.1     # [s] servo Bus Watchdog (98): 5 x 20 ms
    latency_timer_ms: 16.0        # FTDI default; set 1..4 with a tuned U2D2 or the emulator
    diagnostics_period: 1.0       # [s]
