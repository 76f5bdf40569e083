# Scene fixture: a PLY emitter and an OBJ diffuse mesh, both moved by to_world.
name: mesh-fixture
camera: {origin: [0.5, 0.5, 3], target: [0.5, 0.5, 0], fov: 40}
shapes:
  - {type: mesh, file: tetra.obj, material: {type: checkerboard, uv_scale: 2},
     to_world: [{translate: [0, 0, -1]}]}
  - {type: mesh, file: quad.ply, material: {type: diffuse, albedo: 0.5},
     emitter: {radiance: [1, 2, 3]}, to_world: [{translate: [0, 0, 2]}], flip_normals: true}
