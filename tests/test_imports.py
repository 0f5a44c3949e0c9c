"""Lazy imports: ``ftp --help`` and ``import ftp`` load none of the heavy libraries.

Each case runs in a fresh interpreter (this test process has imported
everything already) and inspects its ``sys.modules``; no timing is asserted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import ftp

#: The package's parent, so that the child interpreter imports this very ``ftp``.
SOURCE_ROOT = Path(ftp.__file__).resolve().parent.parent
HEAVY = (
    "pinocchio",
    "scipy.spatial",
    "networkx",
    "matplotlib",
    "meshcat",
    "coal",
    "dask",
    "distributed",
)


def loaded_after(code: str) -> list[str]:
    """The heavy modules in ``sys.modules`` after ``code`` runs in a fresh interpreter."""
    probe = (
        "import json, sys\n"
        f"{code}\n"
        f"print(json.dumps([m for m in {list(HEAVY)!r} if m in sys.modules]))\n"
    )
    path = os.pathsep.join([str(SOURCE_ROOT), os.environ.get("PYTHONPATH", "")])
    result = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHONPATH": path},
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def main_exits(argv: list[str]) -> str:
    """Code that runs ``ftp ARGV`` and swallows the ``SystemExit`` of argparse."""
    return (
        "import contextlib, io\n"
        "from ftp.cli import main\n"
        "out, err = io.StringIO(), io.StringIO()\n"
        "with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err),"
        " contextlib.suppress(SystemExit):\n"
        f"    main({argv!r})\n"
    )


@pytest.mark.parametrize(
    "code",
    [
        "import ftp",
        "import ftp.cli",
        main_exits(["--help"]),
        main_exits(["--version"]),
        main_exits(["plan", "--help"]),
        main_exits(["plan"]),  # an argument error: exit 2
        main_exits(["plan", "task.toml", "--steps", "many"]),
        "import ftp; ftp.FtpError, ftp.TaskFileError, ftp.__version__, dir(ftp)",
    ],
    ids=["import", "import-cli", "help", "version", "plan-help", "missing", "bad-value", "light"],
)
def test_light_paths_load_no_heavy_module(code: str) -> None:
    assert loaded_after(code) == []


@pytest.mark.parametrize(
    ("code", "expected"),
    [
        ("import ftp.planner", {"pinocchio", "scipy.spatial", "networkx", "coal"}),
        ("import ftp; ftp.plan", {"pinocchio", "scipy.spatial", "networkx", "coal"}),
        ("import ftp.viz.figures", {"matplotlib"}),
        ("import ftp.viz.viewer", {"meshcat"}),
    ],
)
def test_the_probe_can_see_heavy_modules(code: str, expected: set[str]) -> None:
    """Non-vacuity: the same probe does find the libraries once they are used."""
    assert expected <= set(loaded_after(code))


def test_every_public_name_resolves_to_its_definition() -> None:
    from ftp import certification, exceptions, pipeline, planner, settings, task
    from ftp.execution import verification as verification_module
    from ftp.model import arm, loaders, robot

    modules = (
        arm,
        certification,
        pipeline,
        exceptions,
        loaders,
        planner,
        robot,
        settings,
        task,
        verification_module,
    )
    for name in ftp.__all__:
        value = getattr(ftp, name)
        if name == "__version__":
            assert isinstance(value, str) and value
            continue
        assert any(getattr(m, name, None) is value for m in modules), name
    assert set(ftp.__all__) <= set(dir(ftp))
    assert set(ftp._LAZY) == set(ftp.__all__) - {"__version__"}
    namespace: dict[str, object] = {}
    exec("from ftp import *", namespace)
    assert set(ftp.__all__) <= set(namespace)


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        ftp.no_such_name  # noqa: B018
    assert not hasattr(ftp, "no_such_name")


@pytest.mark.parametrize(("preset", "expected"), [(None, "PASSIVE"), ("ACTIVE", "ACTIVE")])
def test_openmp_threads_wait_passively_unless_the_user_says(
    preset: str | None, expected: str
) -> None:
    """``import ftp`` sets ``OMP_WAIT_POLICY`` before Pinocchio loads libgomp; a preset stands.

    The spinning OpenMP threads of coal's batched checks otherwise take the
    cores from the kernels' threads that run next (``ftp/__init__.py``).
    """
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if preset is not None:
        env["OMP_WAIT_POLICY"] = preset
    env["PYTHONPATH"] = os.pathsep.join([str(SOURCE_ROOT), os.environ.get("PYTHONPATH", "")])
    probe = "import os, ftp, sys; print(os.environ['OMP_WAIT_POLICY'], 'pinocchio' in sys.modules)"
    result = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, env=env, timeout=120
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [expected, "False"]  # set, and Pinocchio not loaded yet
