# a scene whose bitmap texture is a truncated PNG (used by bad_configs/scene_texture_truncated.yaml)
name: texture-truncated
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: rectangle
    material: {type: bitmap, file: textures/truncated.png}
  - type: rectangle
    to_world: [{translate: [0, 0, 2]}]
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
