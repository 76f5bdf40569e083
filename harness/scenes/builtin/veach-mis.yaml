# Veach's multiple-importance-sampling scene [Veach & Guibas 1995, Fig. 8]: four
# plates of increasing GGX roughness (alpha 0.01, 0.04, 0.1, 0.25; a silver-like
# conductor) reflect four spherical lights of increasing size (radius 0.05 to 1.0)
# and equal power (radiance ~ 1/r^2).  BSDF sampling wins on the sharp plates and
# the large lights, light sampling on the rough plates and the small lights; the
# plate orientations make each plate's center reflect the row of lights toward the
# camera (the lights themselves sit just above the frame).  A dark diffuse floor and back wall add a little indirect light.
# Spheres are tessellated (loader.sphere_mesh, 48 bands) in both renderers.
name: veach-mis
camera:
  origin: [0, 2, 15]
  target: [0, -2.6, 2.5]
  up: [0, 1, 0]
  fov: 26
  fov_axis: x
  resolution: [256, 160]
integrator:
  max_depth: 3
  rr_depth: 5
materials:
  black: {type: diffuse, albedo: 0.0}
  dark: {type: diffuse, albedo: 0.1}
shapes:
  - name: plate0
    type: rectangle
    to_world:
      - scale: [4, 0.45, 1]
      - rotate: {axis: [1, 0, 0], angle: -84.2913}
      - translate: [0.0, -2.8, 4.0]
    material: {type: roughconductor, alpha: 0.01, eta: [0.2, 0.92, 1.1], k: [3.9, 2.45, 2.14]}
  - name: plate1
    type: rectangle
    to_world:
      - scale: [4, 0.45, 1]
      - rotate: {axis: [1, 0, 0], angle: -80.9788}
      - translate: [0.0, -2.2, 2.9]
    material: {type: roughconductor, alpha: 0.04, eta: [0.2, 0.92, 1.1], k: [3.9, 2.45, 2.14]}
  - name: plate2
    type: rectangle
    to_world:
      - scale: [4, 0.45, 1]
      - rotate: {axis: [1, 0, 0], angle: -78.3342}
      - translate: [0.0, -1.5, 1.9]
    material: {type: roughconductor, alpha: 0.1, eta: [0.2, 0.92, 1.1], k: [3.9, 2.45, 2.14]}
  - name: plate3
    type: rectangle
    to_world:
      - scale: [4, 0.45, 1]
      - rotate: {axis: [1, 0, 0], angle: -77.1216}
      - translate: [0.0, -0.75, 1.0]
    material: {type: roughconductor, alpha: 0.25, eta: [0.2, 0.92, 1.1], k: [3.9, 2.45, 2.14]}
  - name: light0
    type: sphere
    to_world:
      - scale: 0.05
      - translate: [-3.75, 0, 0]
    material: black
    emitter: {radiance: 324.0}
  - name: light1
    type: sphere
    to_world:
      - scale: 0.15
      - translate: [-1.25, 0, 0]
    material: black
    emitter: {radiance: 36.0}
  - name: light2
    type: sphere
    to_world:
      - scale: 0.4
      - translate: [1.25, 0, 0]
    material: black
    emitter: {radiance: 5.0625}
  - name: light3
    type: sphere
    to_world:
      - scale: 1.0
      - translate: [3.75, 0, 0]
    material: black
    emitter: {radiance: 0.81}
  - name: floor
    type: rectangle
    to_world:
      - scale: 12
      - rotate: {axis: [1, 0, 0], angle: -90}
      - translate: [0, -4, 0]
    material: dark
  - name: back
    type: rectangle
    to_world:
      - scale: 12
      - translate: [0, 0, -4]
    material: dark
