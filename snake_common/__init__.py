"""
What every part of the project shares, and nothing else: it imports no other package of it.

- :mod:`snake_common.node_runtime` - ``main()`` of every ROS node: --help, signals, executor
- :mod:`snake_common.stop_signals` - SIGINT, SIGTERM and SIGHUP handled whatever the parent left,
  one stop never broken off, every thread's stack on SIGQUIT or SIGUSR1
- :mod:`snake_common.warning_throttle` - one warning per cause per period
- :mod:`snake_common.config` - where ``config/`` is; the one rule for "a name or a path"
- :mod:`snake_common.yaml_values` - numbers such as ``pi/90`` in YAML, YAML files read with errors
  that name the file
"""
