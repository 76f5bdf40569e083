# a scene whose mesh file is a symlink to itself (used by bad_configs/scene_mesh_symlink_loop.yaml)
name: mesh-symlink-loop
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: mesh
    file: meshes/loop.obj
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
