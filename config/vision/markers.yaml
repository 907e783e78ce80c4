# Markers on the head link (docs/conventions.md, section 1): marker k is a flat disc on the link's top
# surface, centred at distance_along_link s_k [m] from the head point P_0 toward P_1 (the head
# link is 2 l = 0.067 m long), at `height` [m] above the floor.
# HSV bounds on OpenCV's scale (H 0..179, S, V 0..255); hsv_low[0] > hsv_high[0] wraps the hue
# through 0 (red).  render_bgr is the colour the simulated cameras paint.
markers:
  detection: colour            # colour | brightness (retro-reflective: >= 3 markers, asymmetric)
  height: 0.030
  diameter: 0.020
  items:
    - name: front
      distance_along_link: 0.016
      hsv_low: [45, 110, 60]   # green
      hsv_high: [75, 255, 255]
      render_bgr: [40, 200, 40]
    - name: rear
      distance_along_link: 0.052
      hsv_low: [135, 110, 60]  # magenta
      hsv_high: [165, 255, 255]
      render_bgr: [200, 40, 200]
  brightness_threshold: 200    # brightness mode only (grey level of the thresholded core)
  blob:
    min_area_px: 6             # a 20 mm disc is ~43 px at 1.47 m with the default cameras
    max_area_px: 5000
    min_roundness: 0.55
  gates:
    max_epipolar_error_px: 2.0
    max_height_error: 0.02       # [m]
    max_spacing_error: 0.004     # [m]
    max_reprojection_error_px: 2.0
  search_window_px: 24         # half-size of the tracking window
  track_memory_frames: 30
