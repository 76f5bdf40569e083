# a scene whose bitmap texture is /dev/zero (used by bad_configs/scene_texture_dev_zero.yaml)
name: texture-dev-zero
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: rectangle
    material: {type: bitmap, file: /dev/zero}
  - type: rectangle
    to_world: [{translate: [0, 0, 2]}]
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
