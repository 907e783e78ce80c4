# A raw (unrectified) stereo pair: the cameras YAML names the two standard camera_info YAML files
# (as ROS camera_calibration writes them; paths relative to this file) instead of giving the
# rectified intrinsics.  The simulated cameras render through the lenses and publish their
# K, D, R and P; vision_node rectifies the marker centroids, not the images.  Pass it as the
# `cameras` file of the simulator (`cameras_config` parameter of stereo_camera_sim_node).
stereo_camera:
  camera_info:
    left: raw_left.yaml
    right: raw_right.yaml
  left_frame_id: stereo_left_optical
  right_frame_id: stereo_right_optical
