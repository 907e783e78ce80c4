"""Head pose from stereo colour markers: what runs on the real robot's camera computer.

Pure modules (no rclpy): :mod:`camera_model`, :mod:`marker_config`, :mod:`image_conversion`,
:mod:`blob_detection`, :mod:`stereo_geometry`, :mod:`marker_tracker`, :mod:`stamp_sync`,
:mod:`frame_processor`, :mod:`floor_shapes`, :mod:`accuracy`, :mod:`camera_calibration`
(``snake calibrate-cameras``).  Node: :mod:`vision_node` (``vision_node``).  The simulated
cameras are in :mod:`snake_sim.cameras`.
"""
