"""The joints over a motion limit at one instant, in words: :func:`over_limit_detail`.

The velocity and the acceleration limits (:mod:`ftp.execution.velocity`,
:mod:`ftp.execution.acceleration`) name the joints over their limits in the
same words in every event and message.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["over_limit_detail"]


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
