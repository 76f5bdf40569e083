# a scene whose bitmap texture is a 107-byte PNG whose header declares 30000 x 30000 texels (used by bad_configs/scene_texture_too_large.yaml)
name: texture-too-large
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: rectangle
    material: {type: bitmap, file: textures/huge-header.png}
  - type: rectangle
    to_world: [{translate: [0, 0, 2]}]
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
