"""
Bags: the MCAP recorder node, the player and the bag tools (info, plot, rerun, recover).

Bags follow rosbag2's conventions exactly (Jazzy, metadata version 9, MCAP storage plugin), so
``ros2 bag info/play``, Foxglove and the ``rosbags`` library open them unchanged.

- :mod:`snake_bag.rosbag2_format` metadata.yaml and YAML conventions (pure)
- :mod:`snake_bag.errors`   the package's errors, all deriving from ``BagError``
- :mod:`snake_bag.bag_writer` crash-safe bag writer (pure; options in ``writer_options``, the
  file in ``direct_file``, the writer thread in ``queued_writer``)
- :mod:`snake_bag.reader`   bag reader with clear errors (pure)
- :mod:`snake_bag.recover`  rebuild truncated MCAP files and metadata.yaml (pure)
- :mod:`snake_bag.recorder`  the recorder's options, topic selection, depths, statistics (pure)
- :mod:`snake_bag.recorder_node`  the recorder node, console script ``recorder_node``
- :mod:`snake_bag.player`   the player's plan and timing (pure)
- :mod:`snake_bag.player_node`  the node that publishes a bag (``snake bag play``)
- :mod:`snake_bag.bag_series`, :mod:`snake_bag.plot`, :mod:`snake_bag.info`, :mod:`snake_bag.rerun`
  the bag tools
- :mod:`snake_bag.cli`      ``snake bag info|play|plot|rerun|recover|reindex``
"""
