# a scene whose mesh file is binary bytes, not OBJ (used by bad_configs/scene_mesh_not_a_mesh.yaml)
name: mesh-not-a-mesh
camera: {origin: [0, 1, 4], target: [0, 0, 0], up: [0, 1, 0], fov: 40, resolution: 16}
shapes:
  - type: mesh
    file: meshes/not-a-mesh.obj
    material: {type: diffuse, albedo: 0.5}
  - type: rectangle
    material: {type: diffuse, albedo: 0.5}
    emitter: {radiance: 1}
