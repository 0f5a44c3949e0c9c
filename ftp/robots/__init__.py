"""Arms written from the way papers describe them (Denavit-Hartenberg tables)."""

from .dh import DH_CONVENTIONS, DHRow, dh_transforms, from_dh

__all__ = ["DH_CONVENTIONS", "DHRow", "dh_transforms", "from_dh"]
