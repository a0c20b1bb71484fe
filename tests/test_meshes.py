"""gmsh generators: named physical groups, waterline split, hollow pile, bar, plate, cache."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gmsh
import numpy as np
import pytest

from meshes import cached_msh, cached_msh_path
from meshes._gmsh import gmsh_session


def read_groups(path):
    """name -> (dim, node coordinates of its elements) read back from the .msh."""
    with gmsh_session("check"):
        gmsh.merge(str(path))
        groups = {}
        for dim, tag in gmsh.model.getPhysicalGroups():
            nodes, coords = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)
            groups[gmsh.model.getPhysicalName(dim, tag)] = (dim, np.reshape(coords, (-1, 3)))
        element_types = gmsh.model.mesh.getElementTypes(3)
        return groups, list(element_types)


def test_solid_cylinder_groups(tmp_path):
    path, generated = cached_msh(tmp_path, "cylinder", diameter=0.5, length=2.0, mesh_size=0.2)
    assert generated
    groups, _ = read_groups(path)
    assert set(groups) == {"base", "top", "wetted_surface", "volume"}
    assert groups["volume"][0] == 3
    np.testing.assert_allclose(groups["base"][1][:, 2], 0.0, atol=1e-12)
    np.testing.assert_allclose(groups["top"][1][:, 2], 2.0, atol=1e-12)
    radius = np.hypot(*groups["wetted_surface"][1][:, :2].T)
    np.testing.assert_allclose(radius, 0.25, rtol=1e-9)


def test_waterline_split_and_hollow_pile(tmp_path):
    path, _ = cached_msh(tmp_path, "cylinder", diameter=0.5, length=2.0, mesh_size=0.2,
                         wall_thickness=0.05, still_water_level=1.2, waterline_refinement=0.5,
                         waterline_band=0.3)
    groups, _ = read_groups(path)
    assert set(groups) == {"base", "top", "wetted_surface", "dry_surface", "inner_surface",
                           "volume"}
    wet, dry = groups["wetted_surface"][1], groups["dry_surface"][1]
    assert wet[:, 2].max() == pytest.approx(1.2) and wet[:, 2].min() == pytest.approx(0.0)
    assert dry[:, 2].min() == pytest.approx(1.2) and dry[:, 2].max() == pytest.approx(2.0)
    np.testing.assert_allclose(np.hypot(*groups["inner_surface"][1][:, :2].T), 0.2, rtol=1e-9)
    base_radius = np.hypot(*groups["base"][1][:, :2].T)
    assert base_radius.min() == pytest.approx(0.2) and base_radius.max() == pytest.approx(0.25)
    # The refinement puts more nodes per unit height near the waterline than far from it.
    near = np.sum(np.abs(wet[:, 2] - 1.2) < 0.1) + np.sum(np.abs(dry[:, 2] - 1.2) < 0.1)
    far = np.sum(np.abs(wet[:, 2] - 0.3) < 0.1)
    assert near > 1.5 * far


def test_second_order_mesh(tmp_path):
    path, _ = cached_msh(tmp_path, "cylinder", diameter=0.5, length=1.0, mesh_size=0.2,
                         order=2)
    _, element_types = read_groups(path)
    assert element_types == [11]  # 10-node tetrahedra


def test_coarse_second_order_mesh_is_the_same_file_in_any_order(tmp_path):
    """h = D/2 at P2: curving leaves no element inverted (smallest scaled Jacobian measured
    0.0104), so gmsh's high-order optimisation, which gave a different file in every process
    and after every earlier mesh, does not run, and the same parameters give the same file."""
    from meshes._gmsh import min_scaled_jacobian

    coarse = dict(diameter=0.5, length=5.0, mesh_size=0.25, order=2)
    first, _ = cached_msh(tmp_path / "first", "cylinder", **coarse)
    cached_msh(tmp_path / "other", "cylinder", diameter=0.5, length=1.0, mesh_size=0.2, order=2)
    again, _ = cached_msh(tmp_path / "again", "cylinder", **coarse)
    assert first.read_bytes() == again.read_bytes()
    # and in another process, where gmsh's optimisation differed too
    script = ("import sys; from meshes import cached_msh; "
              "cached_msh(sys.argv[1], 'cylinder', diameter=0.5, length=5.0, mesh_size=0.25, "
              "order=2)")
    subprocess.run([sys.executable, "-c", script, str(tmp_path / "process")], check=True,
                   cwd=Path(__file__).resolve().parents[1])
    elsewhere, = (tmp_path / "process").glob("mesh_cylinder_*.msh")
    assert elsewhere.read_bytes() == first.read_bytes()
    _, element_types = read_groups(first)
    assert element_types == [11]
    with gmsh_session("quality"):
        gmsh.merge(str(first))
        assert min_scaled_jacobian(3) > 0.0


def test_untangling_leaves_the_optimisation_switched_off():
    """The optimisation (run only for an inverted element) keeps every element valid and does
    not leak its option into the next mesh of the same gmsh session."""
    from meshes._gmsh import min_scaled_jacobian, untangle_second_order

    with gmsh_session("untangle"):
        gmsh.model.occ.addCylinder(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.25)
        gmsh.model.occ.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", 0.25)
        gmsh.model.mesh.generate(3)
        gmsh.model.mesh.setOrder(2)
        untangle_second_order(3)
        assert min_scaled_jacobian(3) > 0.0
        assert gmsh.option.getNumber("Mesh.HighOrderOptimize") == 0


def test_cache_by_parameters(tmp_path):
    first, generated = cached_msh(tmp_path, "cylinder", diameter=0.5, length=1.0, mesh_size=0.2)
    stamp = first.stat().st_mtime_ns
    again, generated_again = cached_msh(tmp_path, "cylinder", diameter=0.5, length=1.0,
                                        mesh_size=0.2)
    assert generated and not generated_again and again == first
    assert first.stat().st_mtime_ns == stamp
    other = cached_msh_path(tmp_path, "cylinder", diameter=0.5, length=1.0, mesh_size=0.25)
    assert other != first


@pytest.mark.parametrize("width", [0.0, 0.04])
def test_bar(tmp_path, width):
    path, _ = cached_msh(tmp_path, "bar", length=0.35, thickness=0.02, width=width,
                         mesh_size=0.01)
    groups, _ = read_groups(path)
    assert set(groups) == {"base", "tip", "wetted_surface", "volume"}
    assert groups["volume"][0] == (3 if width else 2)
    np.testing.assert_allclose(groups["base"][1][:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(groups["tip"][1][:, 0], 0.35, atol=1e-12)


@pytest.mark.parametrize("width", [0.0, 0.3])
def test_plate(tmp_path, width):
    path, _ = cached_msh(tmp_path, "plate", height=1.0, thickness=0.1, width=width,
                         mesh_size=0.05)
    groups, _ = read_groups(path)
    assert set(groups) == {"base", "top", "wetted_surface", "volume"}
    vertical = 2 if width else 1
    np.testing.assert_allclose(groups["base"][1][:, vertical], 0.0, atol=1e-12)
    np.testing.assert_allclose(groups["top"][1][:, vertical], 1.0, atol=1e-12)


def test_rejects_impossible_wall(tmp_path):
    with pytest.raises(ValueError, match="wall_thickness"):
        cached_msh(tmp_path, "cylinder", diameter=0.5, length=1.0, mesh_size=0.2,
                   wall_thickness=0.25)
