"""
Head pose from stereo colour markers: what runs on the real robot's camera computer.

Node: :mod:`vision_node` (``vision_node``), wiring ROS to :mod:`frame_processor`.  Pure modules
(no rclpy) it runs on: :mod:`stamp_sync`, :mod:`image_cdr`, :mod:`image_conversion`,
:mod:`blob_detection`, :mod:`marker_tracker`, :mod:`stereo_geometry`, :mod:`lens` (raw cameras:
centroids undistorted and rectified), :mod:`camera_model`, :mod:`camera_info_yaml` (the standard
camera_info YAML), :mod:`marker_config`; errors: :mod:`errors` (base ``VisionError``).
Offline tools: :mod:`camera_calibration` (``snake calibrate-cameras``) with :mod:`floor_shapes`,
and :mod:`accuracy` (pose error over rendered poses, for the tests and the benchmark).  The
simulated cameras are in :mod:`snake_sim.cameras`.  Overview and measurements: docs/vision.md.
"""
