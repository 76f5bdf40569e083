# a scene whose mesh file is a PLY with a NaN vertex (used by bad_configs/scene_mesh_nan_vertex.yaml)
name: mesh-nan-vertex
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: mesh
    file: meshes/nan-vertex.ply
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
