"""Numerical preimages against the planar 3R arm's closed form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ftp.angles import wrap
from ftp.preimage import KinematicMap, continue_preimage, find_preimage, project
from ftp.preimage.polyline import PreimagePolyline, resample

SPACING = np.deg2rad(0.5)


def closed_form(p: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Sigma(p) of the unit planar 3R arm at absolute link-3 angles ``phi``.

    The wrist w = p - (cos phi, sin phi) is solved by the 2R arm, both elbows;
    returns (2, len(phi), 3), NaN where the wrist is out of reach.
    """
    w = p[None, :] - np.column_stack([np.cos(phi), np.sin(phi)])
    c2 = (np.einsum("ij,ij->i", w, w) - 2.0) / 2.0
    c2 = np.where(np.abs(c2) <= 1.0, c2, np.nan)
    out = []
    for sign in (1.0, -1.0):
        t2 = sign * np.arccos(c2)
        t1 = np.arctan2(w[:, 1], w[:, 0]) - np.arctan2(np.sin(t2), 1.0 + np.cos(t2))
        out.append(wrap(np.column_stack([t1, t2, phi - t1 - t2])))
    return np.array(out)


def analytic_preimage(p: np.ndarray, samples: int = 200_000) -> np.ndarray:
    """Dense sampling of Sigma(p) over the absolute angle phi of link 3."""
    phi = np.linspace(-np.pi, np.pi, samples, endpoint=False)
    w = p[None, :] - np.column_stack([np.cos(phi), np.sin(phi)])
    c2 = (np.einsum("ij,ij->i", w, w) - 2.0) / 2.0
    ok = np.abs(c2) <= 1.0
    w, c2, phi = w[ok], c2[ok], phi[ok]
    out = []
    for sign in (1.0, -1.0):
        t2 = sign * np.arccos(c2)
        t1 = np.arctan2(w[:, 1], w[:, 0]) - np.arctan2(np.sin(t2), 1.0 + np.cos(t2))
        out.append(np.column_stack([t1, t2, phi - t1 - t2]))
    return wrap(np.vstack(out))


@pytest.fixture(scope="module")
def kmap(planar_robot):
    return KinematicMap(planar_robot.chain, planar_robot.space)


def _check_against_closed_form(pre: PreimagePolyline, p: np.ndarray) -> None:
    exact = analytic_preimage(p)
    # every analytic point is within 1e-3 rad of the polyline ...
    _, _, _, dist = pre.locate(exact[::20])
    assert dist.max() < 1e-3
    # ... and every polyline sample within 1e-3 rad of the closed-form solution
    # with the same absolute angle of link 3 (on the nearer elbow branch)
    phi = pre.postures.sum(axis=1)
    branches = closed_form(p, phi)
    d = np.linalg.norm(wrap(branches - pre.postures[None]), axis=2)
    assert np.nanmin(d, axis=0).max() < 1e-3


def test_preimages_along_the_demo_path_match_closed_form(planar_task, kmap):
    rng = np.random.default_rng(0)
    times = np.linspace(0.0, planar_task.duration, 20)
    for p in planar_task.path.position(times):
        pre = find_preimage(kmap, p, SPACING, rng)
        assert pre is not None
        assert pre.n_components == 1  # 1 < |p| < 3: one loop
        _check_against_closed_form(pre, p)


@pytest.mark.parametrize(
    ("point", "components"),
    [((0.5, 0.2), 2), ((0.05, 0.0), 2), ((0.0, -0.8), 2), ((1.5, 1.0), 1), ((2.9, 0.0), 1)],
)
def test_number_of_components(kmap, point, components):
    p = np.array(point)
    pre = find_preimage(kmap, p, SPACING, np.random.default_rng(1))
    assert pre is not None and pre.n_components == components
    _check_against_closed_form(pre, p)


def test_unreachable_point_has_no_preimage(kmap):
    assert find_preimage(kmap, np.array([3.2, 0.0]), SPACING, np.random.default_rng(2)) is None


def test_continuation_follows_the_path(planar_task, kmap):
    rng = np.random.default_rng(3)
    p0, p1 = planar_task.path.position(np.array([0.0, 0.05]))
    pre0 = find_preimage(kmap, p0, SPACING, rng)
    pre1 = continue_preimage(pre0, kmap, p1, SPACING, rng)
    assert pre1 is not None and pre1.n_components == 1
    _check_against_closed_form(pre1, p1)
    steps = pre1.segment_lengths()
    assert steps.max() < 1.01 * SPACING


def test_samples_lie_on_the_preimage(planar_task, kmap):
    p = planar_task.path.position(3.0)
    pre = find_preimage(kmap, p, SPACING, np.random.default_rng(4))
    err, _ = kmap.error_and_jacobian(pre.postures, p, jacobian=False)
    assert np.abs(err).max() < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 1.0), st.integers(0, 10_000))
def test_locate_finds_points_on_segments(frac, index):
    loop = np.column_stack([np.linspace(0, 2 * np.pi, 400, endpoint=False), np.zeros(400)])
    loop = np.column_stack([loop, np.sin(loop[:, 0])])
    pre = PreimagePolyline.from_loops([wrap(loop)])
    i = index % pre.size
    j = pre.next_index[i]
    point = pre.postures[i] + frac * wrap(pre.postures[j] - pre.postures[i])
    a, b, s, dist = pre.locate(point[None])
    assert dist[0] < 1e-9
    located = pre.postures[a[0]] + s[0] * wrap(pre.postures[b[0]] - pre.postures[a[0]])
    assert np.linalg.norm(wrap(located - point)) < 1e-9


@settings(max_examples=30, deadline=None)
@given(st.floats(0.02, 0.98), st.integers(0, 10_000), st.floats(1e-4, 0.3))
def test_location_names_the_segment_and_fraction(frac, index, offset):
    """A posture at fraction s along segment (i, i + 1), pushed off the curve
    perpendicular to it, is located on that segment at s, at its offset."""
    n = 400
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    loop = np.column_stack([np.cos(t), np.sin(t), np.zeros(n)])  # unit circle, z = 0
    pre = PreimagePolyline.from_loops([loop])
    i = index % n
    j = (i + 1) % n
    point = pre.postures[i] + frac * (pre.postures[j] - pre.postures[i])
    point = point + np.array([0.0, 0.0, offset])  # normal to the circle's plane
    loc = pre.locate(point[None])
    assert loc.distance[0] == pytest.approx(offset, abs=1e-12)
    if loc.a[0] == i:
        assert loc.b[0] == j and loc.s[0] == pytest.approx(frac, abs=1e-9)
    else:  # the nearer sample is j: the same point as the segment (j, i) at 1 - s
        assert (loc.a[0], loc.b[0]) == (j, i) and loc.s[0] == pytest.approx(1 - frac, abs=1e-9)
    # reading a value that is linear along the curve returns the fraction
    values = np.zeros(n)
    values[j] = 1.0
    landing = pre.landing_value(values, point[None], joint=0, spacing=1.0)  # keeps theta1
    assert landing.value[0] == pytest.approx(frac, abs=1e-9) and landing.landed[0]
    # snap picks the nearer end (either at an exact tie)
    nearer = {i} if frac < 0.5 - 1e-9 else {j} if frac > 0.5 + 1e-9 else {i, j}
    assert pre.snap(point[None]).sample[0] in nearer


def test_in_set_needs_both_segment_ends_or_a_member_sample():
    t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
    pre = PreimagePolyline.from_loops([np.column_stack([np.cos(t), np.sin(t), np.zeros(100)])])
    middle = 0.5 * (pre.postures[10] + pre.postures[11])
    middle *= 1.0 / np.linalg.norm(middle[:2])  # on the circle, off the chord by ~5e-4
    chord = 0.5 * (pre.postures[10] + pre.postures[11])  # on the polyline
    member = np.zeros(100, dtype=bool)
    member[[10, 11]] = True
    assert pre.in_set(chord[None], member, spacing=1.0)[0]
    assert not pre.in_set(middle[None], member, spacing=1.0)[0]  # 1e-6 tolerance
    member[11] = False
    assert not pre.in_set(chord[None], member, spacing=1.0)[0]
    # the last member of a run is in the set, whichever segment locate picks;
    # the next sample (not a member) is not
    assert pre.in_set(pre.postures[[10]], member, spacing=1.0)[0]
    assert not pre.in_set(pre.postures[[11]], member, spacing=1.0)[0]
    member[:] = False
    member[[11]] = True  # a run of one sample: its own posture only
    assert pre.in_set(pre.postures[[11]], member, spacing=1.0)[0]
    assert not pre.in_set(chord[None], member, spacing=1.0)[0]


def test_resample_keeps_first_vertex_and_spacing():
    theta = np.linspace(0, 2 * np.pi, 50, endpoint=False)
    loop = np.column_stack([np.cos(theta), np.sin(theta), np.zeros(50)])
    out = resample(loop, True, 0.01)
    np.testing.assert_allclose(out[0], loop[0])
    gaps = np.linalg.norm(np.diff(np.vstack([out, out[:1]]), axis=0), axis=1)
    assert gaps.max() < 0.0101 and gaps.min() > 0.009


def test_project_converges_to_the_point(kmap):
    rng = np.random.default_rng(5)
    q, ok = project(kmap, rng.uniform(-np.pi, np.pi, (100, 3)), np.array([1.2, 0.4]), iterations=60)
    err, _ = kmap.error_and_jacobian(q[ok], np.array([1.2, 0.4]), jacobian=False)
    assert ok.mean() > 0.9 and np.abs(err).max() < 1e-9
