# A checkerboard lying flat on the floor (z = 0) for `snake calibrate-cameras --targets
# config/vision/floor_checkerboard.yaml`: 10 x 8 squares of 0.1 m (9 x 7 inner corners as OpenCV
# counts them), the first inner corner at `origin` [m] in world, the board's columns along
# `yaw` [rad] (0: along world x).  All of it must be in view of both cameras; this one lies
# under the default rig, centred on (0.5, 0.8).
floor_checkerboard:
  inner_corners: [9, 7]
  square: 0.10
  origin: [0.10, 0.50]
  yaw: 0.0
  margin: 0.5                    # light border around the squares [squares]
  dark_bgr: [25, 25, 25]         # colours the simulated cameras paint
  light_bgr: [235, 235, 235]
