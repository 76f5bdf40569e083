# A glossy (gold-like GGX roughconductor, alpha 0.08) and a diffuse sphere on a grey
# floor under a lat-long environment map (assets/sky.exr: gradient sky, ground, a
# 2-degree sun of radiance 2000).  All light comes from the environment: its
# importance-sampled NEE and the BSDF samples meet by MIS; the sun's reflection in
# the glossy sphere and the soft shadows are the hard parts.
name: env-glossy
camera:
  origin: [0, 1.2, 5]
  target: [0, 0.6, 0]
  up: [0, 1, 0]
  fov: 40
  fov_axis: x
  resolution: [256, 160]
integrator:
  max_depth: 4
  rr_depth: 5
emitters:
  - type: envmap
    file: assets/sky.exr
    scale: 1.0
    to_world:
      - rotate: {axis: [0, 1, 0], angle: 200}
shapes:
  - name: floor
    type: rectangle
    to_world:
      - scale: 6
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: {type: diffuse, albedo: 0.5}
  - name: glossy
    type: sphere
    to_world:
      - scale: 0.6
      - translate: [-0.75, 0.6, 0]
    material: {type: roughconductor, alpha: 0.08, eta: [0.143, 0.374, 1.442], k: [3.983, 2.385, 1.603]}
  - name: diffuse
    type: sphere
    to_world:
      - scale: 0.6
      - translate: [0.75, 0.6, 0]
    material: {type: diffuse, albedo: [0.7, 0.7, 0.7]}
