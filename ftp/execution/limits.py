"""The joints over a motion limit at one instant, in words: :func:`over_limit_detail`.

The velocity and the acceleration limits (:mod:`ftp.execution.velocity`,
:mod:`ftp.execution.acceleration`) name the joints over their limits in the
same words in every event and message, and summarise their ratios for
``verify.json`` in the same shape.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["over_limit_detail", "ratio_summary", "limits_in_degrees"]


def over_limit_detail(
    ratios: np.ndarray,
    values: np.ndarray,
    joint_names: Sequence[str],
    symbol: str = "theta_dot",
    unit: str = "deg/s",
    kind: str = "velocity",
) -> str:
    """The joints over their limits at one instant, by name, with the ratio.

    E.g. ``"elbow |theta_dot| 95.1 deg/s = 1.06 x its limit"``.

    Args:
        ratios: :math:`|x_j| / \\text{limit}_j` (n,).
        values: :math:`x_j` (n,) [rad/s, or rad/s^2], written in degrees.
        joint_names: The joints' names (n,).
        symbol: The quantity's name in the message.
        unit: Its unit in the message (degrees per second, or per second squared).
        kind: The limit's kind, for the message when no joint is over.
    """
    parts = [
        f"{name} |{symbol}| {abs(np.rad2deg(v)):.4g} {unit} = {r:.4g} x its limit"
        for name, r, v in zip(joint_names, ratios, values, strict=True)
        if r > 1.0
    ]
    return "; ".join(parts) or f"no joint over its {kind} limit"


def ratio_summary(ratios: np.ndarray, joint_names: Sequence[str]) -> dict[str, Any]:
    """``{"max_ratio": ..., "per_joint": {name: ratio}}`` of per-joint ratios (n,), to 1e-6."""
    return {
        "max_ratio": round(float(ratios.max(initial=0.0)), 6),
        "per_joint": {
            name: round(float(r), 6) for name, r in zip(joint_names, ratios, strict=True)
        },
    }


def limits_in_degrees(limit: np.ndarray, joint_names: Sequence[str]) -> dict[str, float | None]:
    """Each joint's limit [rad/s or rad/s^2] in degrees, to 1e-6; ``None`` for no limit (inf)."""
    return {
        name: None if not np.isfinite(x) else round(float(np.rad2deg(x)), 6)
        for name, x in zip(joint_names, limit, strict=True)
    }
