# Depth of field: a thin-lens camera (aperture radius 0.12, focused at 5.5 units,
# the middle cube) looks at three wood-textured cubes at depths 3.2, 5.5 and 9 on a
# textured floor.  The lens adds two dimensions (layout.LENS: dims 2-3, right after
# the pixel); the blur of the near and far cubes integrates the texture's edges over
# the aperture, where stratified and QMC lens samples pay off.  One overhead area
# light and a dim constant environment.
name: dof
camera:
  type: thinlens
  origin: [0, 1.6, 8]
  target: [0, 0.5, 0]
  up: [0, 1, 0]
  fov: 40
  fov_axis: x
  aperture_radius: 0.12
  focus_distance: 5.5
  resolution: [256, 192]
integrator:
  max_depth: 4
  rr_depth: 5
materials:
  wood: {type: bitmap, file: assets/wood.png}
  floor: {type: bitmap, file: assets/wood.png, uv_scale: 6}
emitters:
  - {type: constant, radiance: [0.08, 0.09, 0.11]}
shapes:
  - name: floor
    type: rectangle
    to_world:
      - scale: 10
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: floor
  - name: near
    type: cube
    to_world:
      - scale: 0.5
      - rotate: {axis: [0, 1, 0], angle: 25}
      - translate: [-1.3, 0.5, 4.8]
    material: wood
  - name: middle
    type: cube
    to_world:
      - scale: 0.5
      - rotate: {axis: [0, 1, 0], angle: -15}
      - translate: [0.2, 0.5, 2.5]
    material: wood
  - name: far
    type: cube
    to_world:
      - scale: 0.5
      - rotate: {axis: [0, 1, 0], angle: 40}
      - translate: [1.6, 0.5, -1.0]
    material: wood
  - name: light
    type: rectangle
    to_world:
      - scale: 1.5
      - rotate: {axis: [1, 0, 0], angle: 90}
      - translate: [0, 5, 3]
    material: {type: diffuse, albedo: 0.0}
    emitter: {type: area, radiance: 6.0}
