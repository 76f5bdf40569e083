# a scene whose mesh file is a PLY header declaring 9 million faces (used by bad_configs/scene_mesh_too_many_triangles.yaml)
name: mesh-too-many-triangles
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: mesh
    file: meshes/too-many-triangles.ply
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
