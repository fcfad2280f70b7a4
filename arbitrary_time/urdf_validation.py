"""Placeholder: replaced by the URDF validation module (helper in progress)."""

from __future__ import annotations

from pathlib import Path


def validate_urdf(path: Path, *, allow_bad_inertia: bool = False) -> None:
    """Validate a URDF before Pinocchio sees it (to be implemented)."""
