# Appearance of the simulated stereo scene (stereo_camera_sim_node, snake_sim.cameras.renderer).
scene:
  floor_grey: 150.0
  floor_shading: 0.08          # fractional brightness change across the floor
  body_grey: 45.0              # the dark links
  body_width: 0.040            # [m]; links are boxes from the floor up to the marker height
  noise_sigma: 2.0             # Gaussian pixel noise [grey levels]
  blur_sigma: 0.0              # [px], 0 = none
  lighting_gain: 1.0
  lighting_gradient: 0.0       # fractional gain change from the left to the right image edge
  supersampling: 8             # rays per pixel side for the anti-aliased marker discs
  noise_pool: true             # noise from a pre-drawn pool at a random offset (fast)
