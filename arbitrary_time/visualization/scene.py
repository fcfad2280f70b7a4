"""The meshcat scene of a RobotModel: one object per visual geometry, placed by forward kinematics.

Meshes come from the URDF's files (``.dae``, ``.stl``, ``.obj``), primitives (box, cylinder,
sphere) from their dimensions, colours from the URDF. A mesh file that is missing or unreadable
is drawn as the link's collision shape or a small box instead, with one
:class:`~arbitrary_time.exceptions.MeshFallbackWarning` naming the file.

Scene commands are meshcat's "lowered" command dicts (``{"type": "set_object", "path": ...}``),
ready for ``umsgpack.packb``: the live server streams them over a websocket and the HTML export
embeds them, so neither needs meshcat's own (network-facing) server.
"""

from __future__ import annotations

import io
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Sequence

import coal
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..exceptions import InputFileError, MeshFallbackWarning
from ..files import read_bytes_bounded
from ..meshes import package_dir_hint, resolve_mesh
from ..model import RobotModel

Array = NDArray[np.float64]
Command = dict[str, Any]

SCENE_ROOT = "/meshcat"
ROBOT_PATH = "/meshcat/robot"
GHOST_PATH = "/meshcat/ghost"
CAMERA_OBJECT_PATH = "/Cameras/default/rotated/<object>"

MAX_MESH_BYTES = 256 * 2**20
MESH_LOADERS = {".dae": mg.DaeMeshGeometry, ".stl": mg.StlMeshGeometry, ".obj": mg.ObjMeshGeometry}
FALLBACK_EDGE = 0.05  # edge of the box drawn for a missing mesh [m]
GHOST_COLOR = 0x3FBF6F
GHOST_OPACITY = 0.35
CAMERA_DIRECTION = np.array([0.9, -1.5, 0.7])  # from the arm towards the camera, world frame
CAMERA_DISTANCE = 2.4  # camera distance from the arm's centre, in radii of the arm
MIN_SIZE = 0.2  # smallest scene size [m]

# three.js cylinders run along their local y axis, URDF cylinders along z: rotate +90 deg about x.
Y_TO_Z = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])


def matrix_list(T: Array) -> list[float]:
    """A 4x4 homogeneous transform as the column-major list meshcat expects."""
    return [float(x) for x in np.asarray(T, dtype=float).T.flatten()]


def set_transform(path: str, T: Array) -> Command:
    """Meshcat command placing the node at ``path`` (T: 4x4, metres)."""
    return {"type": "set_transform", "path": path, "matrix": matrix_list(T)}


def set_property(path: str, key: str, value: Any) -> Command:
    """Meshcat command setting a three.js property (``visible``, ``position``...)."""
    return {"type": "set_property", "path": path, "property": key, "value": value}


def rgba_to_int(rgba: Sequence[float] | Array) -> int:
    """An RGB(A) colour with components in [0, 1] as the 0xRRGGBB integer three.js uses."""
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in rgba[:3])
    return (r << 16) | (g << 8) | b


# --- loading the visual geometry, with fallbacks for missing meshes ----------------------------
def load_visual_geometry(model: RobotModel, notes: list[str] | None = None) -> pin.GeometryModel:
    """The visual GeometryModel of ``model``; meshes that cannot be loaded are substituted.

    Every ``<mesh>`` of the URDF is looked up with the one resolver
    (:func:`arbitrary_time.meshes.resolve_mesh`, the same rules as ``atc-sim check``). A mesh
    that is missing or that coal (Pinocchio's loader) cannot read is replaced by the link's
    collision shape when that can be drawn, else by a box of edge ``FALLBACK_EDGE`` stretched
    by the mesh's scale; one :class:`~arbitrary_time.exceptions.MeshFallbackWarning` names each
    file (once, however many links use it), and its message is appended to ``notes``.

    Raises:
        ModelLoadError: the geometry cannot be built even without the meshes.
    """
    if model.geometry_text is None:
        return model.geometry("visual")
    root = ET.fromstring(model.geometry_text)
    folder = model.urdf_path.parent if model.urdf_path is not None else None
    usable: dict[str, Path | None] = {}
    warned: set[str] = set()

    def loadable(filename: str) -> Path | None:
        if filename not in usable:
            path = resolve_mesh(filename, folder, model.package_dirs).path
            usable[filename] = path if path is not None and _coal_loads(path) else None
        return usable[filename]

    for link in root.findall("link"):
        for visual in link.findall("visual"):
            geometry = visual.find("geometry")
            mesh = geometry.find("mesh") if geometry is not None else None
            if geometry is None or mesh is None:
                continue
            filename = mesh.get("filename", "")
            path = loadable(filename)
            if path is not None:
                mesh.set("filename", str(path))
                continue
            what = _substitute(visual, geometry, mesh, link, loadable)
            if filename in warned:
                continue
            warned.add(filename)
            found = resolve_mesh(filename, folder, model.package_dirs)
            why = f"is missing ({package_dir_hint(filename, folder)})" if found.missing \
                else "is unreadable"
            note = f"mesh {filename!r} of link {link.get('name')!r} {why}; drawing {what} instead"
            if notes is not None:
                notes.append(note)
            warnings.warn(note, MeshFallbackWarning, stacklevel=2)
    return model.geometry("visual", ET.tostring(root, encoding="unicode"))


def _substitute(visual: ET.Element, geometry: ET.Element, mesh: ET.Element, link: ET.Element,
                loadable) -> str:
    """Replace a visual mesh by the link's drawable collision shape, or a box; says which."""
    for collision in link.findall("collision"):
        shape = collision.find("geometry")
        if shape is None or len(shape) != 1:
            continue
        element = shape[0]
        if element.tag == "mesh":
            path = loadable(element.get("filename", ""))
            if path is None:
                continue
            element = ET.Element("mesh", {**element.attrib, "filename": str(path)})
        elif element.tag not in ("box", "cylinder", "sphere"):
            continue
        geometry.remove(mesh)
        geometry.append(element)
        origin = collision.find("origin")
        for old in visual.findall("origin"):
            visual.remove(old)
        if origin is not None:
            visual.insert(0, origin)
        return f"its collision {element.tag}"
    geometry.remove(mesh)
    ET.SubElement(geometry, "box", size=" ".join(map(str, _fallback_size(mesh))))
    return "a box"


def _coal_loads(path: Path) -> bool:
    """Whether coal (Pinocchio's mesh loader) can read the mesh file."""
    try:
        coal.MeshLoader().load(str(path), np.ones(3))
    except (ValueError, RuntimeError):
        return False
    return True


def _fallback_size(mesh: ET.Element) -> Array:
    """Box edges [m] replacing a URDF ``<mesh>`` element, from its ``scale`` attribute."""
    try:
        scale = np.array([float(s) for s in mesh.get("scale", "1 1 1").split()])
    except ValueError:
        scale = np.ones(3)
    return fallback_edges(scale)


def fallback_edges(scale: ArrayLike) -> Array:
    """Edges [m] of the box drawn for an unreadable mesh: FALLBACK_EDGE stretched by its scale.

    The scale's proportions are kept, its magnitude is not (a mesh in millimetres, scale 0.001,
    still gives a visible box); no edge is shorter than a tenth of the longest.
    """
    magnitude = np.abs(np.asarray(scale, dtype=float))
    if magnitude.shape != (3,) or not np.all(np.isfinite(magnitude)) or magnitude.max() <= 0:
        magnitude = np.ones(3)
    return FALLBACK_EDGE * np.maximum(magnitude / magnitude.max(), 0.1)


# --- geometry objects as meshcat objects -------------------------------------------------------
def lowered_mesh(geometry: mg.Geometry, material: mg.Material,
                 matrix: Array | None = None) -> Command:
    """A meshcat Mesh object as a dict, with its own transform ``matrix`` (4x4, identity).

    meshcat 0.3's ``Object.lower`` writes a geometry's intrinsic transform row-major where
    three.js reads column-major, so the matrix is written here instead.
    """
    lowered = mg.Mesh(geometry, material).lower()
    lowered["object"]["matrix"] = matrix_list(np.eye(4) if matrix is None else matrix)
    return lowered


def mesh_object(obj: pin.GeometryObject) -> Command | None:
    """The lowered meshcat object of a mesh geometry, read from its file; None if unreadable.

    The mesh is drawn in its URDF colour (a ``.dae`` file's own materials are not used:
    three.js drops parts of some Collada files, e.g. UR's, when it keeps them). Wavefront
    ``.obj`` files are sent as the triangles coal loaded: three.js's OBJ loader fails on files
    whose groups differ in texture coordinates (``mergeBufferGeometries() ... "uv"``), as
    pybullet's Panda meshes do.
    """
    path = Path(obj.meshPath)
    if path.suffix.lower() == ".obj":
        triangles = _ghost_mesh_geometry(obj)
        return lowered_mesh(triangles, _material(obj)) if triangles is not None else None
    loader = MESH_LOADERS.get(path.suffix.lower())
    if loader is None:
        return None
    try:  # a regular file of bounded size only: a FIFO or /dev/zero never hangs the replay
        data = read_bytes_bounded(path, MAX_MESH_BYTES, "mesh file")
        geometry = loader.from_stream(io.BytesIO(data))
    except (InputFileError, UnicodeDecodeError, ValueError):
        return None
    lowered = lowered_mesh(geometry, _material(obj), np.diag([*obj.meshScale, 1.0]))
    lowered["geometries"][0]["type"] = "_meshfile_geometry"  # meshcat 0.3 writes a deprecated name
    return lowered


def _material(obj: pin.GeometryObject, color: int | None = None,
              opacity: float | None = None) -> mg.Material:
    """Phong material with the URDF colour of ``obj`` (or the given colour and opacity)."""
    rgba = np.asarray(obj.meshColor, dtype=float)
    alpha = float(rgba[3]) if opacity is None else opacity
    return mg.MeshPhongMaterial(color=rgba_to_int(rgba) if color is None else color,
                                opacity=alpha, transparent=alpha < 1.0,
                                depthWrite=alpha >= 1.0)


def primitive_geometry(obj: pin.GeometryObject) -> tuple[mg.Geometry, Array] | None:
    """Meshcat geometry of a box, cylinder, sphere or capsule (as a cylinder), and its transform.

    Returns None for anything else (meshes).
    """
    g = obj.geometry
    if isinstance(g, coal.Box):
        return mg.Box([float(x) for x in 2.0 * g.halfSide]), np.eye(4)
    if isinstance(g, coal.Sphere):
        return mg.Sphere(float(g.radius)), np.eye(4)
    if isinstance(g, (coal.Cylinder, coal.Capsule)):
        return mg.Cylinder(2.0 * float(g.halfLength), float(g.radius)), Y_TO_Z
    return None


def _ghost_mesh_geometry(obj: pin.GeometryObject) -> mg.Geometry | None:
    """A loaded mesh's triangles (already scaled) as a meshcat geometry (ghost copy, OBJ)."""
    bvh = obj.geometry
    if not hasattr(bvh, "vertices") or bvh.num_tris == 0:
        return None
    faces = np.array([[t[0], t[1], t[2]] for t in map(bvh.tri_indices, range(bvh.num_tris))],
                     dtype=np.uint32)
    return mg.TriangularMeshGeometry(np.asarray(bvh.vertices(), dtype=np.float32), faces)


def fallback_object(obj: pin.GeometryObject) -> Command:
    """A box in the geometry's colour, drawn by the page if ``obj``'s own object fails there."""
    return lowered_mesh(mg.Box([float(x) for x in fallback_edges(obj.meshScale)]),
                        _material(obj))


def geometry_object(obj: pin.GeometryObject, *, ghost: bool = False,
                    notes: list[str] | None = None) -> Command:
    """The lowered meshcat object drawing one Pinocchio visual geometry.

    A mesh that cannot be read is replaced by a ``FALLBACK_EDGE`` box, with one warning naming
    the file. The ghost copy is translucent and, for meshes, built from the loaded triangles.
    """
    material = _material(obj, GHOST_COLOR, GHOST_OPACITY) if ghost else _material(obj)
    primitive = primitive_geometry(obj)
    if primitive is not None:
        return lowered_mesh(primitive[0], material, primitive[1])
    shape = None
    if ghost:
        shape = _ghost_mesh_geometry(obj)
    else:
        lowered = mesh_object(obj)
        if lowered is not None:
            return lowered
        note = f"mesh file {obj.meshPath!r} of {obj.name!r} cannot be displayed; drawing a " \
            "box instead"
        if notes is not None:
            notes.append(note)
        warnings.warn(note, MeshFallbackWarning, stacklevel=3)
    if shape is None:
        shape = mg.Box([float(x) for x in fallback_edges(obj.meshScale)])
    return lowered_mesh(shape, material)


FLOOR_PATH = f"{SCENE_ROOT}/floor"
FLOOR_COLOR = 0x8A8A8A


def floor_commands(reach: float) -> list[Command]:
    """A square floor grid in the base plane z = 0 covering ``reach`` [m] around the base,
    with lines every 10 cm (every 1 m beyond 10 m), and the base's axes (x red, y green, z blue).
    """
    spacing = 0.1 if reach <= 10 else 1.0
    half = spacing * max(5, int(np.ceil(1.25 * reach / spacing)))
    ticks = np.arange(-half, half + 0.5 * spacing, spacing)
    ends = [[x, -half, 0.0, x, half, 0.0] for x in ticks] + \
        [[-half, y, 0.0, half, y, 0.0] for y in ticks]
    points = np.array(ends, dtype=np.float32).reshape(-1, 3).T
    grid = mg.LineSegments(mg.PointsGeometry(points),
                           mg.LineBasicMaterial(color=FLOOR_COLOR, transparent=True,
                                                opacity=0.6))
    axes = mg.triad(max(0.1, 0.2 * reach))
    return [{"type": "set_object", "path": FLOOR_PATH, "object": grid.lower()},
            {"type": "set_object", "path": f"{FLOOR_PATH}/axes", "object": axes.lower()}]


def node_name(index: int, obj: pin.GeometryObject) -> str:
    """A meshcat path component for geometry ``index`` (slashes would nest nodes)."""
    return f"{index:02d}_{obj.name.replace('/', '_')}"


# --- the scene ---------------------------------------------------------------------------------
class RobotScene:
    """A RobotModel's visual geometry as meshcat objects, with forward-kinematics placements.

    Attributes:
        robot: the RobotModel.
        geometry: its visual GeometryModel (fallback boxes for unreadable meshes).
        paths: meshcat path of each geometry object of the robot, in GeometryModel order.
        ghost_paths: the same for the translucent reference copy.
        size: largest distance of the arm from its base at home [m] (sets arrow lengths).
        substitutes: one note per mesh drawn as a substitute shape (also warned).
    """

    def __init__(self, robot: RobotModel) -> None:
        self.robot = robot
        self.substitutes: list[str] = []
        self.geometry = load_visual_geometry(robot, self.substitutes)
        self._data = robot.model.createData()
        self._gdata = self.geometry.createData()
        names = [node_name(i, o) for i, o in enumerate(self.geometry.geometryObjects)]
        self.paths = [f"{ROBOT_PATH}/{n}" for n in names]
        self.ghost_paths = [f"{GHOST_PATH}/{n}" for n in names]
        self.size = self._size(robot.home())

    def object_commands(self, *, ghost: bool = False) -> list[Command]:
        """``set_object`` commands for the arm, or for its translucent ghost copy."""
        paths = self.ghost_paths if ghost else self.paths
        notes = None if ghost else self.substitutes
        return [{"type": "set_object", "path": path,
                 "object": geometry_object(o, ghost=ghost, notes=notes)}
                for path, o in zip(paths, self.geometry.geometryObjects)]

    def fallback_commands(self) -> dict[str, Command]:
        """Per robot path, the box the page draws if the object sent there fails to load."""
        return {path: {"type": "set_object", "path": path, "object": fallback_object(o)}
                for path, o in zip(self.paths, self.geometry.geometryObjects)}

    def placements(self, q: Array) -> Array:
        """World pose of every geometry at configuration q, shape (n_geometries, 4, 4) [m]."""
        m, d = self.robot.model, self._data
        pin.forwardKinematics(m, d, np.asarray(q, dtype=float))
        pin.updateGeometryPlacements(m, d, self.geometry, self._gdata)
        return np.array([p.homogeneous for p in self._gdata.oMg]).reshape(-1, 4, 4)

    def frame_origins(self, q: Array) -> Array:
        """World positions of every frame of the model at q, shape (n_frames, 3) [m]."""
        m, d = self.robot.model, self._data
        pin.framesForwardKinematics(m, d, np.asarray(q, dtype=float))
        return np.array([f.translation for f in d.oMf])

    def camera_commands(self, configurations: Array | None = None,
                        extra_points: Array | None = None) -> list[Command]:
        """Centre the view on the arm and put the camera where it sees the whole motion.

        The bounding sphere covers every frame and geometry at home and at each of the given
        ``configurations`` (shape (K, nq)), plus ``extra_points`` (shape (P, 3) [m]). The
        viewer's orbit controls always aim at the world origin, so the scene is shifted to
        bring the centre there; the camera is put CAMERA_DISTANCE radii away along
        CAMERA_DIRECTION. meshcat's own grid and axes live in a frame the shift does not
        reach consistently (its grid ended up above the arm), so they are hidden and a floor
        grid is drawn in the scene itself, in the plane of the robot's base (z = 0), with the
        base's axes.
        """
        parts = [self._points(self.robot.home())]
        parts += [self._points(q) for q in (configurations if configurations is not None else ())]
        if extra_points is not None:
            parts.append(np.asarray(extra_points, dtype=float).reshape(-1, 3))
        pts = np.vstack(parts)
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        radius = max(0.5 * MIN_SIZE, float(np.linalg.norm(pts - centre, axis=1).max()))
        shift = np.eye(4)
        shift[:3, 3] = -centre
        offset = CAMERA_DISTANCE * radius * CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION)
        # The camera sits in a y-up child frame rotated +90 deg about x: world (x, y, z) is
        # (x, z, -y) there.
        local = [float(offset[0]), float(offset[2]), float(-offset[1])]
        reach = float(np.linalg.norm(pts[:, :2], axis=1).max())
        return [set_transform(SCENE_ROOT, shift), set_property("/Grid", "visible", False),
                set_property("/Axes", "visible", False), *floor_commands(reach),
                set_property(CAMERA_OBJECT_PATH, "position", local)]

    def _points(self, q: Array) -> Array:
        """Frame origins and geometry centres at q, shape (n, 3) [m]."""
        return np.vstack([self.frame_origins(q), self.placements(q)[:, :3, 3]])

    def _size(self, q: Array) -> float:
        """Largest distance from the base of a frame or geometry at q, at least MIN_SIZE."""
        return max(MIN_SIZE, float(np.linalg.norm(self._points(q), axis=1).max()))
