# A large square area light above a floating square occluder casting a wide
# penumbra on a diffuse ground.  max_depth 2 (direct lighting only) keeps the
# integrand low-dimensional: pixel position (2 dims) + light point (2 dims, plus the
# unused light-choice dim); the visibility term is discontinuous across the penumbra,
# where stratification and QMC help and a fixed sequence bands.
# Penumbra width ~ light size * h_occluder / (h_light - h_occluder) = 1.2 * 0.4 / 1.6,
# against an 0.8-wide occluder: an umbra surrounded by a wide penumbra.
name: soft-shadow
camera:
  origin: [0, 3.2, 3.2]
  target: [0, 0, 0]
  up: [0, 1, 0]
  fov: 45
  fov_axis: x
  resolution: [256, 256]
integrator:
  max_depth: 2
  rr_depth: 5
materials:
  ground: {type: diffuse, albedo: 0.75}
  occluder: {type: diffuse, albedo: [0.6, 0.3, 0.2]}
shapes:
  - name: ground
    type: rectangle
    to_world:
      - scale: 2.5
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: ground
  - name: occluder
    type: rectangle
    to_world:
      - scale: 0.4
      - rotate: {axis: [1, 0, 0], angle: -90}
      - rotate: {axis: [0, 1, 0], angle: 30}
      - translate: [0, 0.4, 0]
    material: occluder
  - name: light
    type: rectangle
    to_world:
      - scale: 0.6
      - rotate: {axis: [1, 0, 0], angle: 90}
      - translate: [0.8, 2.0, -1.0]
    material: {type: diffuse, albedo: 0.0}
    emitter: {type: area, radiance: 6.0}
