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


# --- landings (PreimageMesh.landing_value) on synthetic grids -------------------------------

H = 0.1  # [rad] the grid spacing of _grid_mesh, passed as the mesh spacing


def _two_grids(gap: float) -> PreimageMesh:
    """Two copies of :func:`_grid_mesh`, the second ``gap`` [rad] off along theta4.

    No edge joins them: two components.
    """
    one = _grid_mesh()
    other = one.postures + np.array([0.0, 0.0, 0.0, gap])
    return PreimageMesh(
        np.vstack([one.postures, other]),
        np.vstack([one.triangles, one.triangles + one.size]),
        np.zeros((0, 2), dtype=int),
        slice_joint=0,
    )


@pytest.mark.parametrize("joint", [1, 2])
@pytest.mark.parametrize("weights", [(0.2, 0.5, 0.3), (0.6, 0.3, 0.1), (0.05, 0.05, 0.9)])
def test_landing_in_a_triangle_blends_that_triangles_values(
    joint: int, weights: tuple[float, float, float]
) -> None:
    """A landing above a point of a triangle (off the grid along theta4, by
    less than the radius) reads the barycentric blend of that triangle's
    three values, whichever in-plane joint is locked; random values elsewhere
    (an inverse-distance blend of the nearest vertices would differ)."""
    mesh = _grid_mesh()
    values = np.random.default_rng(3).uniform(0.0, 1.0, mesh.size)
    tri = mesh.triangles[7]
    w = np.array(weights)
    point = w @ mesh.postures[tri]
    landing = point + np.array([0.0, 0.0, 0.0, 0.3 * H])
    value, landed = mesh.landing_value(values, landing[None], joint, H)
    assert landed[0]
    assert value[0] == pytest.approx(w @ values[tri], abs=1e-12)


def test_landing_beyond_the_radius_is_not_landed() -> None:
    """Off the grid by 1.5 spacings (within the old two-spacing reach) is not
    landed; by half a spacing it is."""
    mesh = _grid_mesh()
    values = np.ones(mesh.size)
    inside = mesh.postures[14] + np.array([0.0, 0.03, 0.04, 0.0])
    for offset, expected in ((0.5 * H, True), (1.5 * H, False)):
        landing = inside + np.array([0.0, 0.0, 0.0, offset])
        value, landed = mesh.landing_value(values, landing[None], 1, H)
        assert landed[0] == expected
        assert value[0] == (1.0 if expected else 0.0)


def test_landing_between_two_close_components_is_not_landed() -> None:
    """With a second component half a spacing away, a landing near the first
    is not landed (its nearest vertices are in both); with the second three
    spacings away, the same landing is, with the first component's value."""
    values_one = np.full(_grid_mesh().size, 1.0)
    landing = _grid_mesh().postures[14] + np.array([0.0, 0.03, 0.04, 0.1 * H])
    for gap, expected in ((0.5 * H, False), (3.0 * H, True)):
        mesh = _two_grids(gap)
        assert mesh.n_components == 2
        values = np.concatenate([values_one, np.zeros(len(values_one))])
        value, landed = mesh.landing_value(values, landing[None], 1, H)
        assert landed[0] == expected
        assert value[0] == (1.0 if expected else 0.0)


def test_landing_whose_locked_angle_the_mesh_does_not_reach_is_refused() -> None:
    """The grid has theta1 = 0.3 everywhere. A landing at theta1 = 0.35 (half a
    spacing off the grid, within the radius) is refused with theta1 locked:
    no point of the mesh has its locked angle; with theta2 locked the same
    landing is landed. Within the locked-angle tolerance (a quarter spacing)
    it is landed with theta1 locked too."""
    mesh = _grid_mesh()
    values = np.ones(mesh.size)
    base = mesh.postures[14] + np.array([0.0, 0.03, 0.04, 0.0])
    off = base + np.array([0.5 * H, 0.0, 0.0, 0.0])
    assert not mesh.landing_value(values, off[None], 0, H).landed[0]
    assert mesh.landing_value(values, off[None], 1, H).landed[0]
    near = base + np.array([0.1 * H, 0.0, 0.0, 0.0])
    assert mesh.landing_value(values, near[None], 0, H).landed[0]


def test_landing_keeps_the_locked_angle_across_a_tilted_triangle() -> None:
    """On a grid tilted so theta4 rises with theta2, a landing with theta4
    locked reads the value where the mesh has that theta4, not at its
    nearest point: values linear in theta2 read back the locked angle."""
    mesh = _grid_mesh()
    tilted = mesh.postures.copy()
    tilted[:, 3] = tilted[:, 1]  # theta4 = theta2 on the mesh
    mesh = PreimageMesh(tilted, mesh.triangles, mesh.loop_edges, slice_joint=0)
    values = tilted[:, 1] / tilted[:, 1].max()  # linear in theta2
    # a posture beside the mesh: theta4 = 0.25, theta2 = 0.2 (the nearest
    # point of the mesh has theta2 = theta4 = 0.225, the locked one 0.25)
    landing = np.array([0.3, 0.2, 0.23, 0.25])
    value, landed = mesh.landing_value(values, landing[None], 3, H)
    assert landed[0]
    assert value[0] == pytest.approx(0.25 / tilted[:, 1].max(), abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 3))
def test_level_segment_is_the_closest_point_keeping_the_angle(seed: int, joint: int) -> None:
    """Against the level set sampled exactly (for each u on a fine grid, the
    v that keeps the angle, and the other way round): the point is in the
    triangle, has the angle of ``joint`` nearest the posture's that the
    triangle reaches, and is (to the sampling) the closest such point."""
    from ftp.preimage.mesh import level_segment

    rng = np.random.default_rng(seed)
    postures = rng.uniform(-0.5, 0.5, (3, 4))
    x = rng.uniform(-0.5, 0.5, (1, 4))
    weights, dist, angle_error = level_segment(postures, np.array([[0, 1, 2]]), x, joint)
    assert np.all(weights >= -1e-12) and weights.sum() == pytest.approx(1.0)
    point = weights[0] @ postures
    g = postures[:, joint]
    kept = np.clip(x[0, joint], g.min(), g.max())
    assert point[joint] == pytest.approx(kept, abs=1e-9)
    assert angle_error[0] == pytest.approx(abs(kept - x[0, joint]), abs=1e-12)
    assert dist[0] == pytest.approx(np.linalg.norm(point - x[0]), abs=1e-12)
    # g(u, v) = g0 + u (g1 - g0) + v (g2 - g0) = kept, solved for v (then u)
    t = np.linspace(0.0, 1.0, 20001)
    d1, d2, rest = g[1] - g[0], g[2] - g[0], kept - g[0]
    cand = []
    if abs(d2) > 1e-12:
        cand.append(np.column_stack([t, (rest - t * d1) / d2]))
    if abs(d1) > 1e-12:
        cand.append(np.column_stack([(rest - t * d2) / d1, t]))
    uv = np.vstack(cand)
    uv = uv[(uv >= -1e-12).all(axis=1) & (uv.sum(axis=1) <= 1 + 1e-12)]
    assert len(uv)  # the triangle reaches the kept angle
    level = postures[0] + uv @ (postures[1:] - postures[0])
    best = np.linalg.norm(level - x[0], axis=1).min()
    assert best - 1e-4 <= dist[0] <= best + 1e-12


def _numpy_level_segment(postures, tri, x, joint):
    """The numpy transcription of level_segment's formulas (the kernel's reference)."""
    from ftp.preimage.polyline import segment_point

    count = len(tri)
    rows = np.arange(count)
    q0 = postures[tri[:, 0]]
    e1 = wrap(postures[tri[:, 1]] - q0)
    e2 = wrap(postures[tri[:, 2]] - q0)
    g0 = wrap(q0[:, joint] - x[:, joint])
    g = np.column_stack([g0, g0 + e1[:, joint], g0 + e2[:, joint]])
    level = np.clip(0.0, g.min(axis=1), g.max(axis=1))
    g = g - level[:, None]
    order = np.argsort(g, axis=1, kind="stable")
    lo, mid, hi = order[:, 0], order[:, 1], order[:, 2]
    gl, gm, gh = g[rows, lo], g[rows, mid], g[rows, hi]
    corner = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    cl, cm, ch = corner[lo], corner[mid], corner[hi]

    def fraction(ga: np.ndarray, gb: np.ndarray) -> np.ndarray:
        """Where g crosses 0 from ga to gb, in [0, 1] (0 when they are equal)."""
        span = gb - ga
        return np.clip(np.where(span > 0, -ga / np.where(span > 0, span, 1.0), 0.0), 0.0, 1.0)

    p_uv = cl + fraction(gl, gh)[:, None] * (ch - cl)
    on_low = (gm >= 0.0)[:, None]
    q_low = cl + fraction(gl, gm)[:, None] * (cm - cl)
    q_high = cm + fraction(gm, gh)[:, None] * (ch - cm)
    q_uv = np.where(on_low, np.where((gm > gl)[:, None], q_low, cm), q_high)
    flat = (gh <= gl)[:, None]  # g constant: the side (l, h)
    p_uv, q_uv = np.where(flat, cl, p_uv), np.where(flat, ch, q_uv)
    p_pt = p_uv[:, :1] * e1 + p_uv[:, 1:] * e2
    q_pt = q_uv[:, :1] * e1 + q_uv[:, 1:] * e2
    s, dist = segment_point(wrap(x - q0), p_pt, q_pt)
    point_uv = p_uv + s[:, None] * (q_uv - p_uv)
    weights = np.column_stack([1.0 - point_uv.sum(axis=1), point_uv])
    return weights, dist, np.abs(level)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 3))
def test_level_kernel_matches_the_numpy_formulas(seed: int, joint: int) -> None:
    """Random triangles across the +-pi seam, degenerate ones (a, b, b) and
    ties in the joint's angle: the compiled cut agrees with numpy's to 1e-12."""
    from ftp.preimage.mesh import level_segment

    rng = np.random.default_rng(seed)
    postures = rng.uniform(-np.pi, np.pi, (60, 4))
    postures[50:, joint] = postures[0, joint]  # ties in g
    tri = rng.integers(0, 60, (400, 3))
    tri[:40, 2] = tri[:40, 1]  # bare edges
    x = wrap(postures[tri[:, 0]] + rng.normal(scale=0.3, size=(400, 4)))
    got = level_segment(postures, tri, x, joint)
    want = _numpy_level_segment(postures, tri, x, joint)
    for a, b in zip(got, want):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
