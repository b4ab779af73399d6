"""The ghost's meshes as triangles (calibkit.visual.mesh_geometry): vertex normals against a
closed form, the lowered three.js geometry, and a COLLADA mesh with a URDF scale."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.robots.registry import load_robot
from calibkit.visual.mesh_geometry import ShadedMeshGeometry, loaded_mesh_geometry, vertex_normals
from calibkit.visual.robot_models import scene_robots

# a regular octahedron, faces wound counter-clockwise seen from outside (three.js's front)
OCTAHEDRON = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]],
                      dtype=float)


def octahedron_faces() -> np.ndarray:
    faces = []
    for x in (0, 1):
        for y in (2, 3):
            for z in (4, 5):
                a, b, c = OCTAHEDRON[[x, y, z]]
                outward = np.dot(np.cross(b - a, c - a), a + b + c) > 0
                faces.append([x, y, z] if outward else [x, z, y])
    return np.array(faces, dtype=np.uint32)


def test_vertex_normals_of_an_octahedron_point_out_of_its_vertices():
    """Each vertex touches four equal triangles whose normals (+-1, +-1, +-1)/sqrt(3) sum
    along the vertex: the normal is the vertex itself; an unused vertex gets +z; turning
    every triangle over turns every normal."""
    vertices = np.vstack([OCTAHEDRON * 0.3, [[5.0, 5.0, 5.0]]])
    faces = octahedron_faces()
    normals = vertex_normals(vertices, faces)
    assert normals.dtype == np.float32
    np.testing.assert_allclose(normals[:6], OCTAHEDRON, atol=1e-7)
    np.testing.assert_allclose(normals[6], [0.0, 0.0, 1.0])
    np.testing.assert_allclose(vertex_normals(vertices, faces[:, ::-1])[:6], -OCTAHEDRON,
                               atol=1e-7)


def test_area_weighting():
    """Two triangles at a right angle around a shared edge, one four times the other's area:
    the shared vertices' normal leans 4:1 to the larger one."""
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 2, 0], [0, 0, 0.5]], dtype=float)
    faces = np.array([[0, 1, 2], [0, 3, 1]], dtype=np.uint32)  # normals +z (area 1), +y (1/4)
    expected = np.array([0.0, 0.25, 1.0]) / np.hypot(0.25, 1.0)
    np.testing.assert_allclose(vertex_normals(vertices, faces)[[0, 1]], [expected] * 2,
                               atol=1e-7)


def test_lowered_geometry_carries_positions_normals_and_triangles():
    faces = octahedron_faces()
    lowered = ShadedMeshGeometry(OCTAHEDRON, faces).lower(None)
    assert lowered["type"] == "BufferGeometry"
    attributes = lowered["data"]["attributes"]
    assert sorted(attributes) == ["normal", "position"]
    unpack = {"position": np.float32, "normal": np.float32}
    arrays = {k: np.frombuffer(attributes[k]["array"].data, t).reshape(-1, 3)
              for k, t in unpack.items()}
    np.testing.assert_array_equal(arrays["position"], OCTAHEDRON)
    np.testing.assert_allclose(arrays["normal"], OCTAHEDRON, atol=1e-7)
    index = np.frombuffer(lowered["data"]["index"]["array"].data, np.uint32).reshape(-1, 3)
    np.testing.assert_array_equal(index, faces)


def test_a_scaled_collada_mesh_is_sent_in_its_files_units(tmp_path):
    """coal loads a mesh with the URDF's scale applied, and the viewer's transforms apply it
    again: the triangles sent are the file's own, the same for any scale."""
    ur5 = load_robot("ur5")
    robots = scene_robots(ur5, ur5.chain.table.nominal(), 1.0)
    dae = robots.nominal.visual.geometryObjects[-1].meshPath
    assert dae.endswith(".dae")
    sent = {}
    for scale in ("1 1 1", "2 3 0.5"):
        urdf = tmp_path / f"one_link_{scale.replace(' ', '_')}.urdf"
        urdf.write_text(f'<robot name="one"><link name="base"><visual><geometry><mesh '
                        f'filename="{dae}" scale="{scale}"/></geometry></visual></link></robot>')
        model = pin.buildModelFromUrdf(str(urdf))
        visual = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL)
        geometry = visual.geometryObjects[0]
        sent[scale] = loaded_mesh_geometry(geometry)
        np.testing.assert_allclose(np.asarray(geometry.geometry.vertices()),
                                   sent[scale].vertices * np.array(scale.split(), dtype=float),
                                   rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(sent["2 3 0.5"].vertices, sent["1 1 1"].vertices, atol=1e-6)
    np.testing.assert_array_equal(sent["2 3 0.5"].faces, sent["1 1 1"].faces)
    assert np.ptp(sent["1 1 1"].vertices, axis=0).min() > 0.01  # m: a real mesh
