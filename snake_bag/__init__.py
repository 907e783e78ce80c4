"""Bags: the MCAP recorder node, the player and the bag tools (info, plot, rerun, recover).

Bags follow rosbag2's conventions exactly (Jazzy, metadata version 9, MCAP storage plugin), so
``ros2 bag info/play``, Foxglove and the ``rosbags`` library open them unchanged.

- :mod:`snake_bag.rosbag2_format` metadata.yaml / QoS / YAML conventions (pure)
- :mod:`snake_bag.errors`   the package's errors, all deriving from ``BagError``
- :mod:`snake_bag.bag_writer` crash-safe bag writer (pure; options in ``writer_options``, the
  file in ``direct_file``, the writer thread in ``queued_writer``)
- :mod:`snake_bag.reader`   bag reader with clear errors (pure)
- :mod:`snake_bag.recover`  rebuild truncated MCAP files and metadata.yaml (pure)
- :mod:`snake_bag.recorder_node`  the recorder (rclpy), console script ``recorder_node``
- :mod:`snake_bag.player`   the player (rclpy publishing, pure scheduling)
- :mod:`snake_bag.cli`      ``snake bag info|play|plot|rerun|recover|reindex``
"""
