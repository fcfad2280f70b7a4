"""The one mesh resolver: where a URDF's ``<mesh filename>`` is on disk.

``atc-sim check`` (which lists missing meshes) and the viewer (which draws them) both use
:func:`resolve_mesh`, so what one reports as found is what the other draws.

Rules, in order of the candidates tried:

* ``package://NAME/rest``: ``DIR/NAME/rest`` for each package directory DIR (``load_robot``
  puts the ``--package-dir`` folders first, then the URDF's folder and three of its parents),
  then ``DIR/rest`` when DIR itself is the package (its folder is called NAME); then, as ROS
  finds a package, ``ROOT/rest`` for the package's root: the nearest folder above the URDF
  whose ``package.xml`` names NAME (or that is called NAME and has one), ``P/NAME`` for each
  folder P of ``ROS_PACKAGE_PATH``, ``P/share/NAME`` for each prefix P of
  ``AMENT_PREFIX_PATH``, and example-robot-data's installed ``share/example-robot-data``;
* ``file:///abs/path``: that path; ``file://rel`` and plain relative paths: under the URDF's
  folder, then under each package directory;
* an absolute path: that path.

Other URI schemes (``http://``...) are never fetched; they resolve to nothing.
"""

from __future__ import annotations

import functools
import os
import re
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from .exceptions import ArbitraryTimeError
from .files import read_text_bounded


@dataclass(frozen=True)
class MeshFile:
    """A mesh named by a URDF geometry.

    Attributes:
        filename: the ``filename`` attribute as written.
        candidates: the files it may be, in the order looked at (empty: unsupported scheme).
        path: the first candidate that exists (absolute), or None if the mesh is missing.
    """

    filename: str
    candidates: tuple[Path, ...]
    path: Path | None

    @property
    def missing(self) -> bool:
        """True if no candidate file exists."""
        return self.path is None


def mesh_candidates(filename: str, urdf_dir: Path | None,
                    package_dirs: Sequence[Path]) -> tuple[Path, ...]:
    """The files ``filename`` may name, in the order :func:`resolve_mesh` tries them."""
    dirs = [Path(d) for d in package_dirs]
    if filename.startswith("package://"):
        rest = filename[len("package://"):]
        package, _, inner = rest.partition("/")
        found = [d / rest for d in dirs]
        found += [d / inner for d in dirs if inner and d.name == package]
        if inner:
            found += [root / inner for root in package_roots(package, urdf_dir)]
        return tuple(dict.fromkeys(found))
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    elif "://" in filename:
        return ()
    path = Path(filename)
    if path.is_absolute():
        return (path,)
    first = [urdf_dir / path] if urdf_dir is not None else []
    return tuple(dict.fromkeys([*first, *(d / path for d in dirs)]))


def package_roots(name: str, urdf_dir: Path | None) -> list[Path]:
    """The folders that may be package ``name``'s root, in the order tried (see the module
    docstring); only existing folders.
    """
    roots: list[Path] = []
    if urdf_dir is not None:
        for folder in (urdf_dir, *urdf_dir.parents):
            if _package_name(folder) == name:
                roots.append(folder)
                break
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            roots.append(Path(entry) / name)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            roots.append(Path(prefix) / "share" / name)
    if name == "example-robot-data":
        roots += [Path(entry) / "cmeel.prefix" / "share" / name for entry in sys.path if entry]
    return [r for r in dict.fromkeys(roots) if r.is_dir()]


@functools.lru_cache(maxsize=256)
def _package_name(folder: Path) -> str | None:
    """The ``<name>`` in ``folder/package.xml`` (the folder's name if it has none), or None."""
    manifest = folder / "package.xml"
    try:
        if not manifest.is_file():
            return None
        text = read_text_bounded(manifest, 1 << 20, "package.xml")
    except (OSError, ArbitraryTimeError):
        return None
    match = re.search(r"<name>\s*([^<\s]+)\s*</name>", text)
    return match.group(1) if match else folder.name


def package_dir_hint(filename: str, urdf_dir: Path | None) -> str:
    """One line telling which ``--package-dir`` would resolve a missing mesh."""
    if filename.startswith("package://"):
        package = filename[len("package://"):].partition("/")[0]
        return (f"package {package!r} not found above the URDF, on ROS_PACKAGE_PATH or "
                f"AMENT_PREFIX_PATH: try --package-dir <the folder that contains {package}/>")
    if "://" in filename and not filename.startswith("file://"):
        return "unsupported URI scheme (never fetched)"
    where = f"under {urdf_dir}" if urdf_dir is not None else "(URDF given as text)"
    return f"not found {where}: try --package-dir <the folder the path is relative to>"


def resolve_mesh(filename: str, urdf_dir: Path | None,
                 package_dirs: Sequence[Path]) -> MeshFile:
    """Find the file a URDF mesh reference points to (see the module docstring).

    Args:
        filename: the ``filename`` attribute.
        urdf_dir: the URDF's folder (None for a URDF given as text).
        package_dirs: folders holding the packages that ``package://`` names.
    """
    candidates = mesh_candidates(filename, urdf_dir, package_dirs)
    found = next((p.resolve() for p in candidates if p.is_file()), None)
    return MeshFile(filename, candidates, found)
