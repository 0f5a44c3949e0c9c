"""Preimage meshes for redundancy two, against the planar 4R arm's closed form."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT
from hypothesis import given, settings
from hypothesis import strategies as st

import ftp
from ftp.angles import wrap
from ftp.preimage import KinematicMap, PreimageMesh, find_preimage_mesh

LINK = 0.75  # [m] robots/planar4r.urdf
SPACING = np.deg2rad(4.0)


@pytest.fixture(scope="module")
def kmap() -> KinematicMap:
    robot = ftp.load_urdf(ROOT / "robots" / "planar4r.urdf", "tip", space="xy")
    return KinematicMap(robot.chain, robot.space)


def analytic_solutions(target: np.ndarray, count: int, seed: int) -> np.ndarray:
    """Postures reaching ``target``: random (theta1, theta2), then the 2R closed form."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        t1, t2 = rng.uniform(-np.pi, np.pi, 2)
        elbow = LINK * np.array([np.cos(t1) + np.cos(t1 + t2), np.sin(t1) + np.sin(t1 + t2)])
        d = target - elbow
        c4 = (d @ d - 2 * LINK**2) / (2 * LINK**2)
        if abs(c4) > 1:
            continue
        for sign in (1.0, -1.0):
            t4 = sign * np.arccos(c4)
            phi = np.arctan2(d[1], d[0]) - np.arctan2(LINK * np.sin(t4), LINK + LINK * np.cos(t4))
            out.append([t1, t2, phi - t1 - t2, t4])
    return wrap(np.array(out[:count]))


def surface_distance(mesh: object, points: np.ndarray) -> np.ndarray:
    """Distance [rad] of points to the mesh's triangles, sampled densely on each."""
    from scipy.spatial import cKDTree

    q = mesh.postures  # type: ignore[attr-defined]
    tri = mesh.triangles  # type: ignore[attr-defined]
    a = q[tri[:, 0]]
    ab, ac = wrap(q[tri[:, 1]] - a), wrap(q[tri[:, 2]] - a)
    grid = [(u / 6, v / 6) for u in range(7) for v in range(7 - u)]
    cloud = np.vstack([a + u * ab + v * ac for u, v in grid])
    tree = cKDTree(np.mod(cloud + np.pi, 2 * np.pi), boxsize=2 * np.pi)
    dist, _ = tree.query(np.mod(points + np.pi, 2 * np.pi))
    return np.asarray(dist)


@pytest.mark.parametrize("target", [(1.5, 0.5), (0.6, -0.4), (2.6, 0.3)])
def test_mesh_matches_the_closed_form(kmap: KinematicMap, target: tuple[float, float]) -> None:
    p = np.array(target)
    mesh, _ = find_preimage_mesh(kmap, p, SPACING, np.random.default_rng(0), 32, SPACING)
    err, _ = kmap.error_and_jacobian(mesh.postures, p, jacobian=False)
    assert np.abs(err).max() < 1e-6  # every vertex on f(theta) = p
    solutions = analytic_solutions(p, 300, seed=1)
    e2, _ = kmap.error_and_jacobian(solutions, p, jacobian=False)
    assert np.abs(e2).max() < 1e-9  # the closed form is right
    # every analytic solution is near a vertex ...
    near_vertex, _ = mesh.nearest(solutions)
    assert near_vertex.max() < 2.5 * SPACING
    # ... and most lie on the triangulated surface: the rest fall in the seams
    # left where a slice's loops split, merge or shrink to a point (bridged or
    # open, not triangulated); measured 98%, 99% and 89% (near the outer
    # workspace boundary) for the three targets
    on_surface = surface_distance(mesh, solutions) < 0.25 * SPACING
    assert on_surface.mean() > 0.85
    assert len(mesh.triangles) > 1.5 * mesh.size  # a surface, not a point cloud


def test_landing_value_interpolates_and_rejects_far_postures(kmap: KinematicMap) -> None:
    p = np.array([1.5, 0.5])
    mesh, _ = find_preimage_mesh(kmap, p, SPACING, np.random.default_rng(0), 32, SPACING)
    ones = np.ones(mesh.size)
    value, landed = mesh.landing_value(ones, mesh.postures[:50] + 1e-4, 0, SPACING)
    assert np.allclose(value, 1.0) and landed.all()
    far = wrap(mesh.postures[:5] + np.pi / 2)
    _, landed = mesh.landing_value(ones, far, 0, SPACING)
    assert not landed.any()


def test_region_margins_are_graph_distances_to_outside(kmap: KinematicMap) -> None:
    p = np.array([1.5, 0.5])
    mesh, _ = find_preimage_mesh(kmap, p, SPACING, np.random.default_rng(0), 32, SPACING)
    acceptable = mesh.postures[:, 1] > 0.0  # theta2 > 0: one band of the surface
    regions = mesh.regions(acceptable)
    covered = np.concatenate([r.samples for r in regions])
    assert np.array_equal(np.sort(covered), np.flatnonzero(acceptable))
    for region in regions:
        assert np.all(region.boundary_distance > 0)
        # a vertex's distance to the outside is at least its theta2 distance to 0
        lower = np.abs(mesh.postures[region.samples, 1])
        assert np.all(region.boundary_distance >= lower - SPACING)


@pytest.mark.slow
def test_planar4r_task_plans_and_verifies() -> None:
    task = ftp.load_task(ROOT / "tasks" / "planar4r.toml")
    plan = ftp.plan(task)
    assert plan.fault_tolerant and plan.check() == []
    result = ftp.verify(plan)
    assert result.all_tolerated


def _grid_mesh(m: int = 6, h: float = 0.1) -> PreimageMesh:
    """A flat m x m grid of spacing h in the (theta2, theta3) plane, split into triangles."""
    u, v = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    postures = np.column_stack([np.full(m * m, 0.3), h * u.ravel(), h * v.ravel(), np.zeros(m * m)])
    ids = np.arange(m * m).reshape(m, m)
    a, b = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel()
    c, d = ids[:-1, 1:].ravel(), ids[1:, 1:].ravel()
    triangles = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    return PreimageMesh(postures, triangles, np.zeros((0, 2), dtype=int), slice_joint=0)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.booleans(), st.floats(0.05, 0.45), st.floats(1e-4, 0.02))
def test_mesh_location_names_the_edge_and_fraction(
    pick: int, flip: bool, frac: float, offset: float
) -> None:
    """A posture at fraction s < 1/2 along a grid edge (a, b), pushed off the
    plane of the grid (along theta4), is located on that edge at s, at its
    offset. (Beyond half an edge, another vertex can be nearer than a and b:
    the search covers the edges at the nearest vertex only.)"""
    mesh = _grid_mesh()
    a, b = mesh.edges[pick % len(mesh.edges)][:: -1 if flip else 1]
    point = mesh.postures[a] + frac * (mesh.postures[b] - mesh.postures[a])
    point[3] += offset
    loc = mesh.locate(point[None])
    assert (int(loc.a[0]), int(loc.b[0])) == (int(a), int(b))
    assert loc.s[0] == pytest.approx(frac, abs=1e-9)
    assert loc.distance[0] == pytest.approx(offset, abs=1e-12)
    # the located point is no farther than the nearest vertex
    assert loc.distance[0] <= mesh.nearest(point[None]).distance[0] + 1e-15


def test_mesh_location_of_an_isolated_vertex_is_the_vertex() -> None:
    mesh = PreimageMesh(
        np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]]),
        np.zeros((0, 3), dtype=int),
        np.zeros((0, 2), dtype=int),
        slice_joint=0,
    )
    loc = mesh.locate(np.array([[0.1, 0.0, 0.0, 0.0]]))
    assert (loc.a[0], loc.b[0], loc.s[0]) == (0, 0, 0.0)
    assert loc.distance[0] == pytest.approx(0.1)


def test_mesh_in_set_uses_the_nearest_vertex_within_a_spacing() -> None:
    mesh = _grid_mesh()
    member = np.zeros(mesh.size, dtype=bool)
    member[7] = True
    near = mesh.postures[7] + np.array([0.0, 0.02, 0.0, 0.0])
    assert mesh.in_set(near[None], member, spacing=0.05)[0]
    assert not mesh.in_set(near[None], member, spacing=0.01)[0]  # too far
    member[7] = False
    assert not mesh.in_set(near[None], member, spacing=0.05)[0]
