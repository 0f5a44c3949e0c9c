"""Settings validate themselves: the same checks for Python callers and task files."""

from __future__ import annotations

import math
from dataclasses import fields
from pathlib import Path

import pytest
from conftest import ROOT, SHIPPED
from hypothesis import given
from hypothesis import strategies as st

import ftp

SETTINGS = [ftp.PlannerSettings, ftp.ControllerSettings]
INTEGER_MINIMUM = {"substeps": 1, "correctors": 1, "seeds": 1, "seed": 0, "samples": 8}
TEXT = {"method"}  # one of ftp.settings.METHODS (tests/test_sampled.py)


def real_fields(kind: type) -> list[str]:
    return [f.name for f in fields(kind) if f.name not in INTEGER_MINIMUM and f.name not in TEXT]


@pytest.mark.parametrize("kind", SETTINGS)
@given(value=st.floats(allow_nan=True, allow_infinity=True), data=st.data())
def test_real_settings_accept_exactly_the_positive_finite_numbers(
    kind: type, value: float, data: st.DataObject
) -> None:
    name = data.draw(st.sampled_from(real_fields(kind)))
    if math.isfinite(value) and value > 0:
        assert getattr(kind(**{name: value}), name) == value
    else:
        with pytest.raises(ftp.InvalidSetting) as info:
            kind(**{name: value})
        assert info.value.name == name and name in str(info.value)


@given(value=st.integers(min_value=-5, max_value=5), name=st.sampled_from(sorted(INTEGER_MINIMUM)))
def test_integer_settings_have_a_minimum(value: int, name: str) -> None:
    if value >= INTEGER_MINIMUM[name]:
        assert getattr(ftp.PlannerSettings(**{name: value}), name) == value
    else:
        with pytest.raises(ftp.InvalidSetting, match=f"{name} must be at least"):
            ftp.PlannerSettings(**{name: value})


@pytest.mark.parametrize("value", [2.5, True, "3"])
def test_integer_settings_refuse_other_types(value: object) -> None:
    with pytest.raises(ftp.InvalidSetting, match="substeps must be an integer"):
        ftp.PlannerSettings(substeps=value)  # type: ignore[arg-type]


def test_updated_validates_too() -> None:
    base = ftp.ControllerSettings()
    assert base.updated(rate_hz=None).rate_hz == base.rate_hz  # None: unchanged
    with pytest.raises(ftp.InvalidSetting, match="position_tolerance"):
        base.updated(position_tolerance=math.nan)


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("planner", "spacing_deg", "nan"),
        ("planner", "sigma_min", "-0.01"),
        ("planner", "seeds", "0"),
        ("planner", "substeps", "1.5"),
        ("controller", "position_tolerance", "nan"),
        ("controller", "rate_hz", "inf"),
    ],
)
def test_task_file_names_the_setting(tmp_path: Path, table: str, key: str, value: str) -> None:
    text = SHIPPED.read_text().replace("../robots/", f"{(ROOT / 'robots').as_posix()}/")
    path = tmp_path / "bad_setting.toml"
    path.write_text(f"{text}\n[{table}]\n{key} = {value}\n")
    with pytest.raises(ftp.TaskFileError) as info:
        ftp.load_task(path)
    assert info.value.field == f"{table}.{key}"
    assert "bad_setting.toml" in str(info.value)
