# Material preview: a smooth plastic, a rough plastic (Beckmann, alpha 0.2) and a rough
# glass sphere (GGX, alpha 0.1) on a checkerboard floor, under the lat-long sky of
# env-glossy (assets/sky.exr: gradient sky, ground, a 2-degree sun of radiance 2000).
# The hard parts for a sampler: the sun's delta-like highlight in the smooth coat
# (reached only through the plastic's specular lobe choice), the glossy sun in the rough
# coat, and the caustic and refracted sky through the rough glass.
name: material-preview
camera:
  origin: [0, 1.4, 5]
  target: [0, 0.5, 0]
  up: [0, 1, 0]
  fov: 40
  fov_axis: x
  resolution: [256, 160]
integrator:
  max_depth: 6
  rr_depth: 5
emitters:
  - type: envmap
    file: assets/sky.exr
    scale: 1.0
    to_world:
      - rotate: {axis: [0, 1, 0], angle: 200}
materials:
  floor: {type: checkerboard, color0: 0.6, color1: 0.15, uv_scale: 12}
shapes:
  - name: floor
    type: rectangle
    to_world:
      - scale: 6
      - rotate: {axis: [1, 0, 0], angle: -90}
    material: floor
  - name: plastic
    type: sphere
    to_world:
      - scale: 0.5
      - translate: [-1.15, 0.5, 0]
    material: {type: plastic, diffuse_reflectance: [0.1, 0.27, 0.6]}
  - name: rough-plastic
    type: sphere
    to_world:
      - scale: 0.5
      - translate: [0, 0.5, 0]
    material: {type: roughplastic, diffuse_reflectance: [0.6, 0.15, 0.1], alpha: 0.2}
  - name: rough-glass
    type: sphere
    to_world:
      - scale: 0.5
      - translate: [1.15, 0.5, 0]
    material: {type: roughdielectric, distribution: ggx, alpha: 0.1, int_ior: 1.5, ext_ior: 1.0}
