# a scene whose mesh file is a PLY whose face indexes vertex 7 of 3 (used by bad_configs/scene_mesh_index_out_of_range.yaml)
name: mesh-index-out-of-range
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: mesh
    file: meshes/index-out-of-range.ply
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
