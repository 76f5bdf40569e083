# a scene file with an unknown shape type (used by bad_configs/broken_scene_file.yaml)
name: broken
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: sphere
    material: {type: diffuse, albedo: 0.5}
