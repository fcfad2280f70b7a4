"""Untrusted text (robot, joint and file names from a URDF or a recording) made safe to use.

:func:`file_name_part` turns it into one path component that cannot climb out of a folder or
hide itself; :func:`default_output_dir` derives a run's folder from it plus a hash of the URDF's
path, so two URDFs that name their robot alike never share a folder; :func:`printable`
escapes control characters (newlines, carriage returns, ANSI escape sequences) so that text
printed to the terminal cannot forge lines or colours.
"""

from __future__ import annotations

import hashlib
import re
import unicodedata
from pathlib import Path

OUTPUT_ROOT = Path("atc-out")
MAX_NAME_CHARS = 64
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-]+")


def file_name_part(text: str, fallback: str = "robot") -> str:
    """``text`` as a safe path component: ``[A-Za-z0-9_.-]`` only, no leading dot, at most
    :data:`MAX_NAME_CHARS` characters, ``fallback`` if nothing is left.
    """
    name = _UNSAFE.sub("_", str(text)).lstrip("._")[:MAX_NAME_CHARS].rstrip("_")
    return name or fallback


def default_output_dir(name: str, urdf_path: Path | None = None,
                       root: Path = OUTPUT_ROOT) -> Path:
    """``root/<safe name>`` for a registered robot, ``root/<safe name>-<8 hex>`` for a URDF file
    (the SHA-256 of its resolved path), always directly inside ``root``.
    """
    part = file_name_part(name)
    if urdf_path is not None:
        digest = hashlib.sha256(str(Path(urdf_path).resolve()).encode()).hexdigest()[:8]
        part = f"{part}-{digest}"
    return root / part


def printable(text: object) -> str:
    r"""``str(text)`` with every control or format character escaped (``\n``, ``\x1b``, ...)."""
    return "".join(ch.encode("unicode_escape").decode("ascii")
                   if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp") else ch
                   for ch in str(text))
