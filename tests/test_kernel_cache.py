"""The compiled kernels' cache is emptied when any kernel source changed (numba issue #1833)."""

from __future__ import annotations

from pathlib import Path

import pytest

from ftp.kernels.cache import DIGEST_NAME, refresh_stale_cache, sources_digest


def package(tmp_path: Path) -> Path:
    """A fake kernels package: two sources and a cache with two kernels and a bystander."""
    (tmp_path / "chain.py").write_text("def chain_one(): return 1\n")
    (tmp_path / "alternate.py").write_text("def alternate_kernel(): return chain_one()\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    for name in (
        "alternate.alternate_kernel-3.py311.nbi",
        "alternate.alternate_kernel-3.py311.1.nbc",
    ):
        (cache / name).write_bytes(b"compiled")
    (cache / "chain.cpython-311.pyc").write_bytes(b"bytecode")
    return tmp_path


def compiled(directory: Path) -> set[str]:
    return {p.name for p in (directory / "__pycache__").glob("*.nb[ic]")}


@pytest.fixture(autouse=True)
def _default_cache_dir(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)


def test_an_edit_of_an_inlined_helper_empties_the_whole_cache(tmp_path: Path) -> None:
    directory = package(tmp_path)
    assert refresh_stale_cache(directory)  # no digest yet: built from unknown sources
    for name in (
        "alternate.alternate_kernel-3.py311.nbi",
        "alternate.alternate_kernel-3.py311.1.nbc",
    ):
        (directory / "__pycache__" / name).write_bytes(b"compiled")
    assert not refresh_stale_cache(directory)  # unchanged sources: the cache is kept
    assert len(compiled(directory)) == 2
    (directory / "chain.py").write_text("def chain_one(): return 2\n")  # the helper, not the kernel
    assert refresh_stale_cache(directory)
    assert compiled(directory) == set()
    assert (directory / "__pycache__" / "chain.cpython-311.pyc").exists()  # only numba's files go
    stamp = (directory / "__pycache__" / DIGEST_NAME).read_text()
    assert stamp == sources_digest(directory.glob("*.py"))


def test_a_linked_cache_file_is_not_followed(tmp_path: Path) -> None:
    directory = package(tmp_path)
    victim = tmp_path / "victim.nbi"
    victim.write_bytes(b"not ftp's")
    (directory / "__pycache__" / "x.nbi").symlink_to(victim)
    refresh_stale_cache(directory)
    assert victim.read_bytes() == b"not ftp's"


def test_the_digest_sees_names_and_contents(tmp_path: Path) -> None:
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x")
    b.write_text("y")
    first = sources_digest([a, b])
    assert sources_digest([b, a]) == first  # order of the listing does not matter
    b.write_text("z")
    assert sources_digest([a, b]) != first


def test_with_numba_cache_dir_set_nothing_is_touched(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    directory = package(tmp_path)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    assert not refresh_stale_cache(directory)
    assert len(compiled(directory)) == 2


def probe(module: str, offset: float) -> object:
    """A fresh numba function (not cached on disk) that claims to live in ``module``."""
    import numba

    def add(x: float) -> float:
        return x + offset

    add.__module__ = module
    add.__qualname__ = add.__name__ = f"probe_{module.replace('.', '_')}"
    return numba.njit(cache=False)(add)


def test_compiled_so_far_counts_the_packages_compilations_once_and_no_others():
    from ftp.kernels.compiled import compiled_so_far

    before = compiled_so_far()
    kernel = probe("ftp.kernels.probe", 1.0)
    other = probe("elsewhere.probe", 2.0)
    assert kernel(1.0) == 2.0  # type: ignore[operator]
    assert other(1.0) == 3.0  # type: ignore[operator]
    after = compiled_so_far()
    # the package's function, compiled once; the other module's not counted
    assert after.kernels[len(before.kernels) :] == ("probe_ftp_kernels_probe",)
    assert after.seconds > before.seconds
    assert kernel(2.0) == 3.0  # type: ignore[operator]  # compiled already: nothing new
    assert compiled_so_far() == after
