# a scene whose bitmap texture is an EXR whose header declares 100000 x 100000 texels (used by bad_configs/scene_texture_exr_too_large.yaml)
name: texture-exr-too-large
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: rectangle
    material: {type: bitmap, file: textures/huge-header.exr}
  - type: rectangle
    to_world: [{translate: [0, 0, 2]}]
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
