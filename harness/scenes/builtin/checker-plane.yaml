# A checkerboard plane receding to the horizon, seen directly: the image is pixel
# antialiasing of the texture edges (moire near the horizon), where unrandomized QMC
# shows regular patterns.  The plane is lit by a small, distant "sun" (a 10 x 10
# rectangle ~1400 units away), so next-event estimation is nearly noise-free
# (the integrand varies by < 1% across the light) and BSDF-sampled rays practically
# never reach it: the error is dominated by the 2 pixel dimensions.
# Checks are 1 x 1 units: uv spans [0,1] over 1000 units and uv_scale is 500.
name: checker-plane
camera:
  origin: [0, 1, 4]
  target: [0, 0.75, 0]
  up: [0, 1, 0]
  fov: 60
  fov_axis: x
  resolution: [256, 192]
integrator:
  max_depth: 2
  rr_depth: 5
shapes:
  - name: plane
    type: rectangle
    to_world:
      - scale: 500
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: {type: checkerboard, color0: 0.8, color1: 0.1, uv_scale: 500}
  - name: sun
    type: rectangle
    to_world:
      - scale: 5
      - rotate: {axis: [1, 0, 0], angle: 45}
      - translate: [0, 1000, -1000]
    material: {type: diffuse, albedo: 0.0}
    emitter: {type: area, radiance: 60000}
