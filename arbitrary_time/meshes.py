"""The one mesh resolver: where a URDF's ``<mesh filename>`` is on disk.

``atc-sim check`` (which lists missing meshes) and the viewer (which draws them) both use
:func:`resolve_mesh`, so what one reports as found is what the other draws.

Rules, in order of the candidates tried:

* ``package://NAME/rest``: ``DIR/NAME/rest`` for each package directory DIR (``load_robot``
  puts the ``--package-dir`` folders first, then the URDF's folder and three of its parents),
  then ``DIR/rest`` when DIR itself is the package (its folder is called NAME);
* ``file:///abs/path``: that path; ``file://rel`` and plain relative paths: under the URDF's
  folder, then under each package directory;
* an absolute path: that path.

Other URI schemes (``http://``...) are never fetched; they resolve to nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence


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
