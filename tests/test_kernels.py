"""The compiled kernels against independent answers.

- the chain's FK + Jacobian against Pinocchio to 1e-12 on every shipped arm;
- damped least squares and smallest singular values against numpy's SVD and
  solver (hypothesis over sizes, masks and conditioning);
- the pose log map against scipy;
- whole alternate trajectories against a re-implementation here with
  Pinocchio and numpy, one posture at a time;
- threads: the same answers on one thread and on two.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import TASKS, pin_reference
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import ftp
from ftp import kernels
from ftp.exceptions import InvalidSetting
from ftp.linalg import (
    damped_inverses,
    damped_least_squares,
    reduced_above_floor,
    reduced_smallest_singular_values,
    smallest_singular_values,
)
from ftp.planner import PlanningProblem
from ftp.planner.problem import Margins
from ftp.planner.sweep import (
    LANDING_TOLERANCE,
    MIN_CORRECTORS,
    trace_alternate_causes,
    trace_alternate_reference,
)
from ftp.preimage.tracing import project

SHIPPED_TASKS = sorted(TASKS.glob("*.toml"))


@pytest.fixture(scope="module", params=[p.stem for p in SHIPPED_TASKS])
def shipped_robot(request) -> ftp.Robot:
    return ftp.load_task(TASKS / f"{request.param}.toml").build_robot()


def test_chain_matches_pinocchio_on_every_shipped_arm(shipped_robot):
    robot = shipped_robot
    rng = np.random.default_rng(7)
    q_batch = rng.uniform(-np.pi, np.pi, (600, robot.n))  # above PARALLEL_ROWS: threads too
    state = robot.chain.evaluate(q_batch)
    frame = robot.model.frames[robot.tip_frame_id].name
    pos, rot, jac = pin_reference(robot.model, frame, q_batch)
    np.testing.assert_allclose(state.tip_position_world, pos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(state.tip_rotation_world, rot, rtol=0, atol=1e-12)
    np.testing.assert_allclose(state.jacobian_world, jac, rtol=0, atol=1e-12)
    # non-vacuity: the comparison sees a one-joint offset
    moved = robot.chain.evaluate(q_batch + 1e-9 * np.eye(robot.n)[0])
    assert np.abs(moved.tip_position_world - pos).max() > 1e-12 or robot.n == 0


def _numpy_dls(jac, rhs, keep, damping, threshold, constant):
    """The damped least-squares step by SVD and numpy's solver, one matrix at a time."""
    x = np.zeros((len(jac), jac.shape[2]))
    sigma = np.zeros(len(jac))
    for p, (j, b, k) in enumerate(zip(jac, rhs, keep)):
        jk = j * k[None, :]
        sigma[p] = np.linalg.svd(jk, compute_uv=False)[-1] if jk.shape[0] <= jk.shape[1] else 0.0
        lam2 = constant
        if threshold > 0 and sigma[p] < threshold:
            lam2 += damping**2 * (1.0 - (sigma[p] / threshold) ** 2)
        x[p] = jk.T @ np.linalg.solve(jk @ jk.T + lam2 * np.eye(len(jk)), b)
    return x, sigma


@settings(max_examples=60, deadline=None)
@given(
    m=st.integers(1, 6),
    extra=st.integers(1, 2),
    seed=st.integers(0, 2**31 - 1),
    squash=st.floats(1e-4, 1.0),
)
def test_damped_least_squares_matches_numpy(m, extra, seed, squash):
    rng = np.random.default_rng(seed)
    n = m + extra
    jac = rng.normal(size=(40, m, n))
    jac[:, -1, :] *= squash  # near-singular rows exercise the damping
    rhs = rng.normal(size=(40, m))
    locked = np.zeros((40, n), dtype=bool)
    locked[np.arange(40), rng.integers(0, n, 40)] = rng.random(40) < 0.7
    damping, threshold = 0.01, 0.05
    got = damped_least_squares(jac, rhs, locked, damping, threshold, sigma=True)
    want_x, want_sigma = _numpy_dls(jac, rhs, ~locked, damping, threshold, 0.0)
    # sigma = sqrt(lambda_min(J J^T)): sigma^2 is exact to rounding of |J|^2
    norm2 = (jac**2).sum(axis=(1, 2))
    np.testing.assert_allclose(got.sigma**2, want_sigma**2, rtol=1e-9, atol=1e-14 * norm2.max())
    scale = 1.0 + np.abs(want_x).max()
    np.testing.assert_allclose(got.x, want_x, rtol=0, atol=1e-8 * scale)
    assert np.all(got.x[locked] == 0.0)
    # the constant damping alone (the projections' Newton step)
    plain = damped_least_squares(jac, rhs, constant=1e-9)
    want_plain, _ = _numpy_dls(jac, rhs, np.ones((40, n), bool), 0.0, 0.0, 1e-9)
    tolerance = 1e-6 * (1 + np.abs(want_plain).max())
    np.testing.assert_allclose(plain.x, want_plain, rtol=0, atol=tolerance)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(1, 6), extra=st.integers(0, 2), seed=st.integers(0, 2**31 - 1))
def test_damped_inverses_are_the_columns_bit_for_bit(m, extra, seed):
    """One factorisation for the m unit right-hand sides gives what m separate
    solves give, bit for bit, and J^T (J J^T + lambda^2 I)^-1 by numpy."""
    rng = np.random.default_rng(seed)
    n = m + extra
    jac = rng.normal(size=(30, m, n))
    jac[:15, -1, :] *= 1e-3  # damped rows
    jac[20:, :, rng.integers(0, n)] = 0.0  # a locked (zeroed) column
    damping, threshold = 0.01, 0.05
    got = damped_inverses(jac, damping, threshold)
    for a in range(m):
        column = damped_least_squares(
            jac, np.broadcast_to(np.eye(m)[a], (30, m)), None, damping, threshold, sigma=True
        )
        np.testing.assert_array_equal(got.inverse[:, :, a], column.x)
        np.testing.assert_array_equal(got.sigma, column.sigma)
    want = np.stack(
        [
            _numpy_dls(
                jac,
                np.broadcast_to(np.eye(m)[a], (30, m)),
                np.ones((30, n), bool),
                damping,
                threshold,
                0.0,
            )[0]
            for a in range(m)
        ],
        axis=2,
    )
    np.testing.assert_allclose(got.inverse, want, rtol=0, atol=1e-8 * (1 + np.abs(want).max()))
    assert (got.sigma[:15] < threshold).any()  # non-vacuity: damping was active


@settings(max_examples=40, deadline=None)
@given(m=st.integers(1, 6), seed=st.integers(0, 2**31 - 1))
def test_smallest_singular_values_match_svd(m, seed):
    rng = np.random.default_rng(seed)
    n = m + 1
    jac = rng.normal(size=(30, m, n)) * rng.uniform(1e-3, 2.0, (30, 1, 1))
    want = np.linalg.svd(jac, compute_uv=False)[:, -1]
    atol = 1e-14 * (jac**2).sum(axis=(1, 2)).max()  # on sigma^2, as above
    np.testing.assert_allclose(smallest_singular_values(jac) ** 2, want**2, rtol=1e-9, atol=atol)
    reduced = reduced_smallest_singular_values(jac)
    for j in range(n):
        want_j = np.linalg.svd(np.delete(jac, j, axis=2), compute_uv=False)[:, -1]
        np.testing.assert_allclose(reduced[j] ** 2, want_j**2, rtol=1e-9, atol=atol)


@settings(max_examples=40, deadline=None)
@given(m=st.integers(1, 6), seed=st.integers(0, 2**31 - 1), floor=st.floats(1e-3, 1.0))
def test_the_floor_test_agrees_with_the_singular_values(m, seed, floor):
    rng = np.random.default_rng(seed)
    n = m + 1
    jac = rng.normal(size=(50, m, n)) * rng.uniform(1e-3, 2.0, (50, 1, 1))
    want = np.stack(
        [np.linalg.svd(np.delete(jac, j, axis=2), compute_uv=False)[:, -1] for j in range(n)]
    )
    got = reduced_above_floor(jac, floor)
    clear = np.abs(want - floor) > 1e-9 * (1 + floor)  # away from the boundary itself
    np.testing.assert_array_equal(got[clear], want[clear] > floor)
    assert got.any() or not (want > floor).any()


def test_min_eigenvalue_of_a_known_matrix():
    # eigenvalues 1, 2, ..., 6 in a random orthonormal basis
    rng = np.random.default_rng(3)
    basis, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    g = basis @ np.diag(np.arange(1.0, 7.0)) @ basis.T
    assert kernels.min_eig_sym(g, np.empty((6, 6))) == pytest.approx(1.0, abs=1e-13)
    assert kernels.min_eig_sym(np.diag([3.0, 0.5, 2.0]), np.empty((3, 3))) == 0.5


def test_rotation_vectors_match_scipy():
    rng = np.random.default_rng(11)
    rotations = list(Rotation.random(400, random_state=12).as_matrix())
    for angle in (0.0, 1e-9, 1e-4, 1e-3, 2e-3, np.pi - 1e-6, np.pi):  # series and edges
        axis = rng.normal(size=3)
        rotations.append(Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)).as_matrix())
    rel = np.ascontiguousarray(rotations)
    got = np.empty((len(rel), 3))
    kernels.rotvec_kernel(0, len(rel), rel, got)
    want = Rotation.from_matrix(rel).as_rotvec()
    near_pi = np.linalg.norm(want, axis=1) > np.pi - 1e-5  # +-phi are the same rotation there
    np.testing.assert_allclose(got[~near_pi], want[~near_pi], rtol=0, atol=1e-12)
    same = np.minimum(
        np.abs(got[near_pi] - want[near_pi]).max(axis=1),
        np.abs(got[near_pi] + want[near_pi]).max(axis=1),
    )
    assert same.max() < 1e-6


def _independent_alternate(problem, q0, keep, k):
    """One alternate trajectory, here: Pinocchio FK + J, scipy's log, numpy's solver."""
    robot, settings_, law = problem.robot, problem.settings, problem.resolution
    space = robot.space
    model, data, fid = robot.model, robot.model.createData(), robot.tip_frame_id
    sub = np.linspace(problem.times[k], problem.times[k + 1], settings_.substeps + 1)[1:]
    goal = problem.targets[k + 1]
    lower = robot.lower + problem.margins.limit_rad
    upper = robot.upper - problem.margins.limit_rad

    def error_jacobian(q, target):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        pose = data.oMf[fid]
        j6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        d = space.position_dim
        err = [target - pose.translation[:d]]
        rows = [j6[:d]]
        if space.name == "pose":
            rel = space.rotation_tool_world @ pose.rotation.T
            err.append(Rotation.from_matrix(rel).as_rotvec())
            rows.append(j6[3:])
        elif space.name == "axis":  # the task space's numpy formulas (tested by differences)
            err.append(space._orientation_error(pose.rotation[None])[0])
            rows.append(space._orientation_jacobian(j6[None, 3:], pose.rotation[None])[0])
        return np.concatenate(err), np.vstack(rows)

    def step(q, target):
        err, jac = error_jacobian(q, target)
        x, sigma = _numpy_dls(jac[None], err[None], keep[None], law.damping, law.threshold, 0.0)
        return q + x[0], sigma[0]

    q = q0.copy()
    in_limits = above = True
    first = min(MIN_CORRECTORS[robot.r], settings_.correctors)
    for target in [*problem.task.path.position(sub), *([goal] * first)]:
        q, sigma = step(q, target)
        above &= sigma >= problem.sigma_floor
        in_limits &= bool(np.all((q >= lower) & (q <= upper)))
    landed = np.linalg.norm(error_jacobian(q, goal)[0]) < LANDING_TOLERANCE
    for _ in range(settings_.correctors - first):
        if not (in_limits and above and not landed):
            break
        q, sigma = step(q, goal)
        above &= sigma >= problem.sigma_floor
        in_limits &= bool(np.all((q >= lower) & (q <= upper)))
        landed = np.linalg.norm(error_jacobian(q, goal)[0]) < LANDING_TOLERANCE
    return q, in_limits, above, landed


@pytest.mark.parametrize(
    ("name", "margins"),
    [
        ("planar3r_paredis", None),
        ("rmms_circle", None),
        ("panda_pose", None),
        ("ur5_axis", None),
        # a floor above the damping threshold (the kernel's exact sigma) and a limit margin
        ("rmms_circle", Margins(sigma_factor=2.5, limit_rad=0.05)),
        ("panda_pose", Margins(sigma_factor=2.5, limit_rad=0.05)),
    ],
)
def test_alternate_kernel_matches_an_independent_implementation(name, margins):
    problem = PlanningProblem.from_task(ftp.load_task(TASKS / f"{name}.toml"))
    if margins is not None:
        problem = problem.refined(margins=margins)
        assert problem.sigma_floor > problem.resolution.threshold
    robot = problem.robot
    rng = np.random.default_rng(5)
    k = 2
    lower = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    upper = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    q, ok = project(problem.kmap, rng.uniform(lower, upper, (400, robot.n)), problem.targets[k], 40)
    q = q[ok][:60]
    locked = np.zeros(q.shape, dtype=bool)
    locked[np.arange(len(q)), np.arange(len(q)) % robot.n] = True
    got = trace_alternate_causes(problem, q, locked, k)
    outcomes = set()
    for p in range(len(q)):
        end, in_limits, above, landed = _independent_alternate(problem, q[p], ~locked[p], k)
        np.testing.assert_allclose(got.postures[p], end, rtol=0, atol=1e-9)
        assert (got.in_limits[p], got.above_floor[p], got.landed[p]) == (in_limits, above, landed)
        outcomes.add((in_limits, above, landed))
    assert (True, True, True) in outcomes  # some land: the comparison is not of failures only
    ref = trace_alternate_reference(problem, q, locked, k)
    # the same kernels underneath: bit for bit (the axis's error is numpy's there)
    np.testing.assert_allclose(ref.postures, got.postures, rtol=0, atol=1e-12)
    for flag in ("in_limits", "above_floor", "landed", "within_velocity"):
        np.testing.assert_array_equal(getattr(ref, flag), getattr(got, flag), err_msg=flag)


def test_threads_give_the_same_answers(monkeypatch, planar_problem):
    q = np.random.default_rng(2).uniform(-np.pi, np.pi, (3000, planar_problem.robot.n))
    monkeypatch.setenv("FTP_THREADS", "1")
    one = planar_problem.robot.chain.evaluate(q)
    sig_one = reduced_smallest_singular_values(one.jacobian_world[:, :2])
    monkeypatch.setenv("FTP_THREADS", "2")
    two = planar_problem.robot.chain.evaluate(q)
    sig_two = reduced_smallest_singular_values(two.jacobian_world[:, :2])
    np.testing.assert_array_equal(one.jacobian_world, two.jacobian_world)
    np.testing.assert_array_equal(sig_one, sig_two)


@pytest.mark.parametrize("text", ["0", "-1", "two", "1.5"])
def test_bad_thread_counts_are_refused(monkeypatch, text):
    monkeypatch.setenv("FTP_THREADS", text)
    with pytest.raises(InvalidSetting, match="FTP_THREADS"):
        kernels.thread_count()


def test_thread_count_defaults_to_the_usable_cores(monkeypatch):
    monkeypatch.delenv("FTP_THREADS", raising=False)
    assert kernels.thread_count() >= 1
    monkeypatch.setenv("FTP_THREADS", "3")
    assert kernels.thread_count() == 3


class _BatchPathOnly:
    """A forward map that offers no compiled projection (project's numpy loop runs)."""

    def __init__(self, kmap):
        self.kmap, self.n = kmap, kmap.n

    def newton_steps(self, *args, **kwargs):
        return self.kmap.newton_steps(*args, **kwargs)

    def project_compiled(self, *args, **kwargs):
        return None


@pytest.mark.parametrize("name", ["planar3r_paredis", "panda_pose", "planar4r"])
def test_compiled_projection_is_the_batch_loop(name):
    """project() runs compiled, one posture or a batch; it takes the very same
    steps as the numpy loop (bit for bit), on the arm and with a joint held:
    the loop steps every row until all have converged, so a row that
    converged early takes the later steps too."""
    from ftp.preimage.slicing import FixedJointMap

    problem = PlanningProblem.from_task(ftp.load_task(TASKS / f"{name}.toml"))
    rng = np.random.default_rng(0)
    starts = rng.uniform(-3.0, 3.0, (40, problem.robot.n))
    converged = 0
    mixed = 0
    for kmap, cut in ((problem.kmap, 0), (FixedJointMap(problem.kmap, 1, 0.3), 1)):
        free = starts if cut == 0 else np.delete(starts, 1, axis=1)
        # single postures, a batch near the preimage (all converge, after
        # different numbers of steps), the whole batch (some never do)
        on, _ = project(_BatchPathOnly(kmap), free[:12], problem.targets[0], iterations=60)
        near = on + rng.normal(0.0, 0.05, on.shape)
        batches = [q[None] for q in free] + [near, free]
        for batch in batches:
            for iterations in (8, 60):
                got = project(kmap, batch, problem.targets[0], iterations=iterations)
                want = project(_BatchPathOnly(kmap), batch, problem.targets[0], iterations)
                np.testing.assert_array_equal(got.postures, want.postures)
                np.testing.assert_array_equal(got.converged, want.converged)
                converged += int(got.converged.sum())
                mixed += int(0 < got.converged.sum() < len(batch))
    assert 0 < converged < 2 * 2 * (2 * len(starts) + 12)  # both outcomes were compared
    assert mixed > 0  # a batch where some rows converged and some did not


def _lexsort_heads(groups, values, count):
    """The old selection: the head of each group in lexsort((values, groups)) order."""
    order = np.lexsort((values, groups))
    head = order[np.r_[True, groups[order][1:] != groups[order][:-1]]]
    best = np.full(count, -1)
    best[groups[head]] = head
    return best


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), size=st.integers(1, 300))
def test_group_argmin_is_the_lexsort_head(seed, size):
    rng = np.random.default_rng(seed)
    groups = rng.integers(0, 40, size)
    values = np.round(rng.uniform(0, 3, size), 1)  # ties within groups
    values[rng.random(size) < 0.1] = np.inf  # landings on no element
    got = kernels.group_argmin(groups, values, 40)
    np.testing.assert_array_equal(got, _lexsort_heads(groups, values, 40))


def _old_ladder_choices(qa, qb):
    """The marching choices of the old Python loop in mesh._ladder (numpy norms)."""
    from ftp.angles import wrap

    m, p = len(qa), len(qb)
    i = j = 0
    out = []
    while i < m or j < p:
        ai, an, bj, bn = i % m, (i + 1) % m, j % p, (j + 1) % p
        advance = j >= p or (
            i < m and np.linalg.norm(wrap(qa[an] - qb[bj])) <= np.linalg.norm(wrap(qb[bn] - qa[ai]))
        )
        out.append(advance)
        i, j = (i + 1, j) if advance else (i, j + 1)
    return np.array(out)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), m=st.integers(3, 40), p=st.integers(3, 40))
def test_ladder_choices_are_the_old_loops(seed, m, p):
    """Two loops around the torus, one shifted: the compiled marching makes the
    choices the Python loop made (random reals: no exact ties)."""
    rng = np.random.default_rng(seed)
    angles_a = np.sort(rng.uniform(-np.pi, np.pi, m))
    angles_b = np.sort(rng.uniform(-np.pi, np.pi, p))
    qa = np.column_stack([angles_a, np.sin(angles_a), 0.1 * np.ones(m), rng.normal(0, 0.01, m)])
    noise = rng.normal(0, 0.01, p)
    qb = np.column_stack([angles_b, np.sin(angles_b) + 0.05, 0.2 * np.ones(p), noise])
    got = kernels.ladder_kernel(np.ascontiguousarray(qa), np.ascontiguousarray(qb))
    np.testing.assert_array_equal(got, _old_ladder_choices(qa, qb))
    assert got.sum() == m and (~got).sum() == p  # each loop walked once


def test_a_batch_of_the_wrong_width_is_refused(planar_robot):
    from ftp.exceptions import ShapeError

    with pytest.raises(ShapeError):
        planar_robot.chain.evaluate(np.zeros((4, planar_robot.n + 1)))


def _scipy_locate(pre, q_batch):
    """The polyline location as numpy and scipy's periodic k-d tree computed it (the old code)."""
    from scipy.spatial import cKDTree

    from ftp.angles import TWO_PI
    from ftp.preimage.base import Location, torus_box
    from ftp.preimage.polyline import segment_point

    i = cKDTree(torus_box(pre.postures), boxsize=TWO_PI).query(torus_box(q_batch))[1]
    best = None
    for other in (pre.next_index[i], pre.prev_index[i]):
        valid = other >= 0
        j = np.where(valid, other, i)
        s, dist = segment_point(q_batch, pre.postures[i], pre.postures[j])
        s = np.where(valid, s, 0.0)
        if best is None:
            best = Location(i.copy(), j, s, dist)
        else:
            take = dist < best.distance
            best = Location(
                best.a,
                np.where(take, j, best.b),
                np.where(take, s, best.s),
                np.where(take, dist, best.distance),
            )
    return best


def _scipy_landing(pre, values, ends, joint, spacing):
    """The landing value and test as numpy computed them before the kernel."""
    from ftp.angles import wrap

    a, b, s, dist = _scipy_locate(pre, ends)
    qa, qb = pre.postures[a, joint], pre.postures[b, joint]
    keeps = np.abs(wrap(qa + s * wrap(qb - qa) - ends[:, joint])) < 0.25 * spacing
    return (1.0 - s) * values[a] + s * values[b], (dist < 2.0 * spacing) & keeps


@pytest.mark.parametrize("closed", [True, False])
def test_polyline_location_matches_scipys_tree_and_numpy(planar_problem, closed):
    """The compiled nearest sample, segment location and landing are the old numpy/scipy ones.

    On a preimage of the demo path (open: the same samples as an open
    polyline), postures near the curve and anywhere on the torus (unwrapped
    by whole turns): the same nearest sample and segment, s and distance to
    1e-12, the same landing values and verdicts.
    """
    from ftp.preimage import find_preimage
    from ftp.preimage.polyline import PreimagePolyline

    pre = find_preimage(
        planar_problem.kmap,
        planar_problem.targets[0],
        planar_problem.spacing,
        np.random.default_rng(1),
    )
    assert pre is not None
    if not closed:
        pre = PreimagePolyline.from_loops([pre.postures], [False])
    rng = np.random.default_rng(2)
    near = pre.postures[rng.integers(0, pre.size, 3000)] + rng.normal(0.0, 0.01, (3000, 3))
    far = rng.uniform(-np.pi, np.pi, (1000, 3)) + 2 * np.pi * rng.integers(-2, 3, (1000, 3))
    q = np.vstack([near, far])
    got, want = pre.locate(q), _scipy_locate(pre, q)
    assert np.array_equal(got.a, want.a) and np.array_equal(got.b, want.b)
    np.testing.assert_allclose(got.s, want.s, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got.distance, want.distance, rtol=0, atol=1e-12)
    values = rng.uniform(0.0, 1.0, pre.size)
    spacing = planar_problem.spacing
    for joint in range(3):
        value, landed = pre.landing_value(values, q, joint, spacing)
        want_value, want_landed = _scipy_landing(pre, values, q, joint, spacing)
        np.testing.assert_allclose(value, want_value, rtol=0, atol=1e-12)
        assert np.array_equal(landed, want_landed)
        assert 0 < landed.sum() < len(q)  # both verdicts occur
    # non-vacuity: the samples and segments vary, and a shifted curve's answers differ
    assert len(np.unique(got.a)) > pre.size // 2 and (got.b == got.a).sum() <= 2
    shifted = PreimagePolyline.from_loops([np.roll(pre.postures, 1, axis=0) + 0.05], [closed])
    assert not np.array_equal(shifted.locate(q).a, want.a)


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 300), st.integers(1, 7), st.integers(0, 10_000))
def test_torus_tree_finds_the_nearest_sample(size, n, seed):
    """:func:`ftp.kernels.build_tree`'s search against brute force over every sample.

    Random samples and postures (clustered, and unwrapped by whole turns):
    the found sample's torus distance is the smallest, and the first such
    on an exact tie only if it is one.
    """
    from ftp.angles import wrap
    from ftp.preimage.polyline import PreimagePolyline

    rng = np.random.default_rng(seed)
    samples = rng.uniform(-np.pi, np.pi, (size, n)) * rng.uniform(0.05, 1.0)
    pre = PreimagePolyline.from_loops([samples], [False])
    q = rng.uniform(-np.pi, np.pi, (50, n)) + 2 * np.pi * rng.integers(-1, 2, (50, n))
    found = pre.locate(q).a
    brute = np.linalg.norm(wrap(q[:, None, :] - pre.postures[None]), axis=2)
    np.testing.assert_allclose(brute[np.arange(50), found], brute.min(axis=1), rtol=0, atol=1e-12)
    if size > 1:  # non-vacuity: the farthest sample is not the answer
        assert not np.allclose(brute[np.arange(50), brute.argmax(axis=1)], brute.min(axis=1))


def test_run_rows_waits_for_every_block_and_nests_without_deadlock(monkeypatch):
    """A block's error arrives once every block is done; a call from a pool thread runs inline."""
    import threading
    import time

    monkeypatch.setenv("FTP_THREADS", "2")
    out = np.zeros(1000)

    def failing(start: int, stop: int, target: np.ndarray) -> None:
        if start == 0:  # the calling thread's block fails at once
            raise ValueError("first block")
        time.sleep(0.2)  # the pool's block is still writing then
        target[start:stop] = 1.0

    with pytest.raises(ValueError, match="first block"):
        kernels.run_rows(failing, len(out), out)
    assert (out[500:] == 1.0).all()  # the other block had ended before the error was raised

    names: list[str] = []

    def inner(start: int, stop: int, target: np.ndarray) -> None:
        names.append(threading.current_thread().name)
        target[start:stop] += 1.0

    def outer(start: int, stop: int, target: np.ndarray) -> None:
        kernels.run_rows(inner, len(target), target)  # each outer block: every row once

    nested = np.zeros(4 * kernels.PARALLEL_ROWS)
    worker = threading.Thread(target=kernels.run_rows, args=(outer, 1000, nested), daemon=True)
    worker.start()
    worker.join(timeout=30)
    assert not worker.is_alive()  # no deadlock on the one-thread pool
    assert (nested == 2.0).all()  # two outer blocks, each running the inner over every row
    assert any(n.startswith("ftp-kernel") for n in names)  # one of them inline on the pool
