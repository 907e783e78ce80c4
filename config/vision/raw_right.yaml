# Raw camera of the simulated stereo pair with a distorting lens (a typical 2.8-4 mm S-mount
# lens: plumb bob k1 k2 p1 p2 k3), in the layout ROS camera_calibration writes.  K and D: the raw
# camera; R: the rectifying rotation, 0.57 deg about the camera y axis (a toe-in of the pair);
# P: the rectified projection, identical to config/vision/cameras.yaml's pair.
# Named by config/vision/cameras_raw.yaml.
image_width: 640
image_height: 480
camera_name: stereo/right
camera_matrix:
  rows: 3
  cols: 3
  data: [563.0, 0.0, 317.0,
         0.0, 561.0, 243.0,
         0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.28, 0.07, 0.001, -0.0005, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [0.999950000417, 0.0, 0.009999833334,
         0.0, 1.0, 0.0,
         -0.009999833334, 0.0, 0.999950000417]
projection_matrix:
  rows: 3
  cols: 4
  data: [554.2562584220408, 0.0, 319.5, -166.27687752661222,
         0.0, 554.2562584220408, 239.5, 0.0,
         0.0, 0.0, 1.0, 0.0]
