"""``plan.npz`` by :func:`ftp.io.npz_bytes` (issue 25): what ``np.savez_compressed`` wrote, faster.

The members that hardly deflate (random floating-point samples) are stored, the
others deflated at zlib's level 1; the archive must read back, by
:func:`numpy.load` and by the result readers (:func:`ftp.bounded.read_npz`),
to exactly the arrays ``np.savez_compressed`` gives for the same input.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
from conftest import SHIPPED

import ftp
from ftp.bounded import ArraySpec, read_npz
from ftp.io import NPZ_SAMPLE_BYTES, npz_bytes
from ftp.results import load_saved_plan, save_plan


def arrays_of(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as archive:
        return {name: archive[name] for name in archive.files}


def reference_npz(**arrays: np.ndarray) -> bytes:
    """What ``npz_bytes`` wrote before: ``np.savez_compressed``."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)  # type: ignore[arg-type]
    return buf.getvalue()


def sample_arrays() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    return {
        "postures": rng.uniform(-np.pi, np.pi, (40_000, 3)),  # hardly deflates: stored
        "component": np.repeat(np.arange(5), 20_000),  # deflates well
        "in_s": rng.uniform(size=(3, 30_000)) < 0.5,
        "small": np.array([1.5, -2.0]),
        "empty": np.zeros((0, 6), dtype=int),
        "found": np.array(True),
        "joint_names": np.array(["joint1", "joint_two"]),
        "fortran": np.asfortranarray(rng.normal(size=(300, 4))),
    }


def test_the_archive_reads_back_as_savez_compressed_wrote_it() -> None:
    arrays = sample_arrays()
    got, want = arrays_of(npz_bytes(**arrays)), arrays_of(reference_npz(**arrays))
    assert list(got) == list(want) == list(arrays)
    for name in arrays:
        assert got[name].dtype == want[name].dtype, name
        assert got[name].shape == want[name].shape, name
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)
        assert got[name].tobytes() == want[name].tobytes(), name


def test_incompressible_members_are_stored_the_others_deflated() -> None:
    """The rule, and that it can tell the two apart (non-vacuity)."""
    data = npz_bytes(**sample_arrays())
    with zipfile.ZipFile(io.BytesIO(data)) as archive:
        methods = {info.filename: info.compress_type for info in archive.infolist()}
        sizes = {info.filename: info.file_size for info in archive.infolist()}
    assert methods["postures.npy"] == zipfile.ZIP_STORED
    assert sizes["postures.npy"] >= NPZ_SAMPLE_BYTES
    assert methods["component.npy"] == zipfile.ZIP_DEFLATED
    assert methods["in_s.npy"] == zipfile.ZIP_DEFLATED
    assert methods["small.npy"] == zipfile.ZIP_DEFLATED
    assert len(data) < sum(sizes.values())  # something did shrink
    assert npz_bytes(**sample_arrays()) == data  # the same arrays, the same bytes


def test_the_result_reader_reads_it() -> None:
    arrays = sample_arrays()
    specs = {
        "postures": ArraySpec("f", 3 * 40_000, 2, 3),
        "component": ArraySpec("iu", 100_000, 1),
        "in_s": ArraySpec("b", 90_000, 2),
        "small": ArraySpec("f", 2, 1),
        "empty": ArraySpec("iu", 0, 2, 6),
        "found": ArraySpec("b", 1, 0),
        "joint_names": ArraySpec("U", 2, 1, max_itemsize=64),
        "fortran": ArraySpec("f", 1200, 2, 4),
    }
    read = read_npz("sample.npz", npz_bytes(**arrays), specs, required=list(specs))
    for name, value in arrays.items():
        np.testing.assert_array_equal(read[name], value, err_msg=name)


def test_a_saved_plan_loads_back(tmp_path: Path) -> None:
    """A small planar plan saved and read by ``load_saved_plan``: the same sets and trajectory."""
    from dataclasses import replace

    task = replace(ftp.load_task(SHIPPED), steps=12)
    task = replace(task, settings=replace(task.settings, spacing_deg=4.0))
    plan = ftp.plan(task, certified=False)
    save_plan(plan, tmp_path / "out", figures=False)
    saved = load_saved_plan(tmp_path / "out")
    assert saved.trajectory is not None and plan.trajectory is not None
    np.testing.assert_array_equal(saved.trajectory, plan.trajectory)
    np.testing.assert_array_equal(saved.times, plan.times)
    with np.load(tmp_path / "out" / "plan.npz") as archive:
        postures = archive["postures"]
    np.testing.assert_array_equal(postures, np.vstack([s.preimage.postures for s in plan.sets]))
