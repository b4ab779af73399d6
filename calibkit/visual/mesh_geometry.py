"""A URDF mesh as meshcat triangles: the vertices and triangles Pinocchio (coal) loaded from
the mesh file, with vertex normals, as one binary three.js BufferGeometry.

The nominal ghost is drawn in one translucent colour, so a COLLADA file's own materials do not
matter for it; sending its triangles instead of the COLLADA text makes a scene smaller (the
UR5's meshes: 2.3 MB instead of 6.7 MB) and quicker to open (the browser parses no XML for the
ghost).
"""

from __future__ import annotations

import coal
import meshcat.geometry as g
import numpy as np
import pinocchio as pin


class ShadedMeshGeometry(g.TriangularMeshGeometry):
    """meshcat's triangle mesh with a ``normal`` attribute: three.js lights a BufferGeometry
    through its vertex normals only (without them a Phong material shows one flat colour)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        super().__init__(vertices, faces)
        self.normals = vertex_normals(self.vertices, self.faces)

    def lower(self, object_data):
        """The three.js BufferGeometry, meshcat's with the ``normal`` attribute added."""
        lowered = super().lower(object_data)
        lowered["data"]["attributes"]["normal"] = g.pack_numpy_array(self.normals.T)
        return lowered


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals (n, 3) float32 of ``vertices``: the sum of the normals of the triangles
    around each vertex weighted by their area (a vertex on no triangle gets +z)."""
    corners = vertices.astype(float)[faces]
    face_normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.zeros((len(vertices), 3))
    for corner in range(3):
        np.add.at(normals, faces[:, corner], face_normals)
    length = np.linalg.norm(normals, axis=1)
    normals[length == 0.0] = (0.0, 0.0, 1.0)
    length[length == 0.0] = 1.0
    return (normals / length[:, None]).astype(np.float32)


def loaded_mesh_geometry(geometry: pin.GeometryObject) -> ShadedMeshGeometry | None:
    """The triangles coal loaded for ``geometry``'s mesh, in the mesh file's own units (coal
    applies ``meshScale`` when loading; the viewer's transforms apply it again), or None when
    there are none or the scale has a zero."""
    mesh = geometry.geometry
    scale = np.asarray(geometry.meshScale, dtype=float)
    if not isinstance(mesh, coal.BVHModelBase) or mesh.num_tris == 0 or not np.all(scale):
        return None
    vertices = np.asarray(mesh.vertices(), dtype=float) / scale
    triangle = mesh.tri_indices
    faces = np.empty((mesh.num_tris, 3), dtype=np.uint32)
    for k in range(mesh.num_tris):
        corners = triangle(k)
        faces[k] = corners[0], corners[1], corners[2]
    return ShadedMeshGeometry(vertices, faces)
