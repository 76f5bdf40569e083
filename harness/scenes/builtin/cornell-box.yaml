# Mitsuba 3's mitsuba.cornell_box() (scalar_rgb, Mitsuba 3.9): same transforms,
# reflectances, light radiance, camera and integrator depth.  The only intended
# difference is the pixel filter: box here (both renderers), Gaussian in Mitsuba's dict.
# The transform steps reproduce Mitsuba's T.translate(..) @ T.rotate(..) @ T.scale(..)
# chains (listed here in the order they act on the points: scale, rotate, translate).
name: cornell-box
camera:
  origin: [0, 0, 3.9]
  target: [0, 0, 0]
  up: [0, 1, 0]
  fov: 39.3077
  fov_axis: smaller
  resolution: [256, 256]
integrator:
  max_depth: 8
  rr_depth: 5
materials:
  white: {type: diffuse, albedo: [0.885809, 0.698859, 0.666422]}
  green: {type: diffuse, albedo: [0.105421, 0.37798, 0.076425]}
  red: {type: diffuse, albedo: [0.570068, 0.0430135, 0.0443706]}
shapes:
  - name: light
    type: rectangle
    to_world:
      - scale: [0.23, 0.19, 0.19]
      - rotate: {axis: [1, 0, 0], angle: 90}
      - translate: [0, 0.99, 0.01]
    material: white
    emitter: {type: area, radiance: [18.387, 13.9873, 6.75357]}
  - name: floor
    type: rectangle
    to_world:
      - rotate: {axis: [1, 0, 0], angle: -90}
      - translate: [0, -1, 0]
    material: white
  - name: ceiling
    type: rectangle
    to_world:
      - rotate: {axis: [1, 0, 0], angle: 90}
      - translate: [0, 1, 0]
    material: white
  - name: back
    type: rectangle
    to_world:
      - translate: [0, 0, -1]
    material: white
  - name: green-wall
    type: rectangle
    to_world:
      - rotate: {axis: [0, 1, 0], angle: -90}
      - translate: [1, 0, 0]
    material: green
  - name: red-wall
    type: rectangle
    to_world:
      - rotate: {axis: [0, 1, 0], angle: 90}
      - translate: [-1, 0, 0]
    material: red
  - name: small-box
    type: cube
    to_world:
      - scale: 0.3
      - rotate: {axis: [0, 1, 0], angle: -17}
      - translate: [0.335, -0.7, 0.38]
    material: white
  - name: large-box
    type: cube
    to_world:
      - scale: [0.3, 0.61, 0.3]
      - rotate: {axis: [0, 1, 0], angle: 18.25}
      - translate: [-0.33, -0.4, -0.28]
    material: white
