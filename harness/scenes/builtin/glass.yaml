# A glass sphere (dielectric, IOR 1.5 in air) on a diffuse floor in front of a wall,
# lit by a 1.2 x 1.2 area light: the sphere focuses a caustic onto the floor,
# reached only by long specular chains (camera -> floor -> glass -> glass -> light,
# found by BSDF sampling: NEE is blind through delta surfaces).  max_depth 10 lets
# light pass the sphere and reflect inside it; Russian roulette uses Mitsuba's
# max(throughput) * eta^2.
name: glass
camera:
  origin: [0, 2.2, 5.5]
  target: [0, 0.5, 0]
  up: [0, 1, 0]
  fov: 38
  fov_axis: x
  resolution: [256, 192]
integrator:
  max_depth: 10
  rr_depth: 5
materials:
  white: {type: diffuse, albedo: 0.75}
shapes:
  - name: floor
    type: rectangle
    to_world:
      - scale: 5
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: white
  - name: wall
    type: rectangle
    to_world:
      - scale: 5
      - translate: [0, 0, -2.5]
    material: {type: diffuse, albedo: [0.6, 0.65, 0.75]}
  - name: sphere
    type: sphere
    to_world:
      - scale: 0.7
      - translate: [0, 0.7, 0]
    material: {type: dielectric, int_ior: 1.5, ext_ior: 1.0}
  - name: light
    type: rectangle
    to_world:
      - scale: 0.6
      - rotate: {axis: [1, 0, 0], angle: 90}
      - rotate: {axis: [0, 0, 1], angle: 35}
      - translate: [-1.6, 3.0, 0.6]
    material: {type: diffuse, albedo: 0.0}
    emitter: {type: area, radiance: 25}
