"""Recorded trajectories as meshcat frames: input checks, downsampling, force arrows, animations.

A :class:`Playback` binds a trajectory (t, q, optional reference q_ghost, optional forces) to a
:class:`~arbitrary_time.visualization.scene.RobotScene`. For each sample it gives the pose of
every scene node; the live viewer sends those as ``set_transform`` commands, the HTML export
packs them (downsampled) into one meshcat ``set_animation`` command.
"""

from __future__ import annotations

from typing import Mapping

import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ParameterError
from .scene import (
    SCENE_ROOT,
    Y_TO_Z,
    Array,
    Command,
    RobotScene,
    lowered_mesh,
    set_property,
    set_transform,
)

ForceMap = Mapping[str, tuple[np.ndarray, np.ndarray]]

FORCE_PATH = f"{SCENE_ROOT}/forces"
FORCE_COLORS = {"true": 0xD62728, "estimated": 0x1F77B4}
FORCE_PALETTE = (0x2CA02C, 0xFF7F0E, 0x9467BD, 0x8C564B, 0xE377C2)
ARROW_LENGTH = 0.3  # the longest arrow, as a fraction of the scene size
SHAFT_RADIUS = 0.008  # fractions of the scene size
HEAD_LENGTH = 0.05
HEAD_RADIUS = 0.02
FORCE_EPS = 1e-3  # forces below this [N] (or 1e-3 of the largest) are drawn as no arrow
MIN_SHAFT = 1e-6  # [m], keeps the shaft's scale matrix invertible


def check_trajectory(nq: int, t: np.ndarray, q: np.ndarray, q_ghost: np.ndarray | None = None,
                     forces: ForceMap | None = None
                     ) -> tuple[Array, Array, Array | None, dict[str, tuple[Array, Array]]]:
    """Validated float copies of a recorded trajectory.

    Args:
        nq: configuration size of the robot.
        t: sample times, shape (N,), finite and non-decreasing [s].
        q: configurations, shape (N, nq), finite.
        q_ghost: reference configurations drawn as a ghost, shape (N, nq), or None.
        forces: name -> (points (N, 3) [m], vectors (N, 3) [N]), world frame; NaN rows are
            drawn as no arrow.

    Raises:
        ParameterError: a shape or value is wrong.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ParameterError("t", f"shape {t.shape}", "shape (N,) with N >= 1")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
        raise ParameterError("t", "non-finite or decreasing times", "finite, non-decreasing")
    n = t.size
    q = _check_array("q", q, (n, nq))
    if q_ghost is not None:
        q_ghost = _check_array("q_ghost", q_ghost, (n, nq))
    checked = {}
    for name, (points, vectors) in (forces or {}).items():
        checked[str(name)] = (_check_array(f"forces[{name!r}] points", points, (n, 3), nan=True),
                              _check_array(f"forces[{name!r}] vectors", vectors, (n, 3), nan=True))
    return t, q, q_ghost, checked


def _check_array(name: str, a: np.ndarray, shape: tuple[int, int], nan: bool = False) -> Array:
    """``a`` as a float array of the given shape; finite unless ``nan`` allows NaN rows."""
    a = np.asarray(a, dtype=float)
    if a.shape != shape:
        raise ParameterError(name, f"shape {a.shape}", f"shape {shape}")
    if not nan and not np.all(np.isfinite(a)):
        raise ParameterError(name, "non-finite values", "finite values")
    return a


def frame_indices(t: Array, *, fps: float = 30.0, max_frames: int | None = None) -> NDArray:
    """Indices of the samples to show: at most ``fps`` per second of ``t`` and ``max_frames``.

    The first and last samples are always kept; between them the samples nearest to evenly
    spaced times are taken (each once).

    Args:
        t: sample times, shape (N,), non-decreasing [s].
        fps: frames per second of recorded time [1/s].
        max_frames: cap on the number of frames, or None.
    """
    duration = float(t[-1] - t[0])
    count = int(np.floor(duration * fps)) + 1
    if max_frames is not None:
        count = min(count, max_frames)
    if count < 2:
        return np.array([0] if duration == 0 else [0, t.size - 1])
    targets = t[0] + np.linspace(0.0, duration, count)
    right = np.clip(np.searchsorted(t, targets), 1, t.size - 1)
    left = right - 1
    nearest = np.where(targets - t[left] <= t[right] - targets, left, right)
    return np.unique(np.concatenate([[0], nearest, [t.size - 1]]))


def force_color(name: str, index: int) -> int:
    """Arrow colour: red for "true", blue for "estimated", a palette for other names."""
    return FORCE_COLORS.get(name, FORCE_PALETTE[index % len(FORCE_PALETTE)])


class ForceArrows:
    """Force vectors drawn as arrows from their points of application, on one common scale.

    The largest force of the whole run gets ``ARROW_LENGTH * size``; forces below FORCE_EPS
    (or a thousandth of the largest) and NaN rows are hidden.

    Attributes:
        names: the forces' names, in drawing order.
        scale: arrow length per newton [m/N].
    """

    def __init__(self, forces: Mapping[str, tuple[Array, Array]], size: float) -> None:
        self._forces = dict(forces)
        self.names = list(self._forces)
        self._size = size
        magnitudes = [np.linalg.norm(v, axis=1) for _, v in self._forces.values()]
        finite = np.concatenate([m[np.isfinite(m)] for m in magnitudes] or [np.zeros(0)])
        largest = float(finite.max()) if finite.size else 0.0
        self._threshold = max(FORCE_EPS, 1e-3 * largest)
        self.scale = ARROW_LENGTH * size / largest if largest > 0 else 0.0

    @staticmethod
    def path(name: str) -> str:
        """Meshcat path of the arrow group of force ``name``."""
        return f"{FORCE_PATH}/{name.replace('/', '_')}"

    def object_commands(self) -> list[Command]:
        """``set_object`` commands of every arrow: a unit shaft and a cone head along +z."""
        r, h, rh = (self._size * k for k in (SHAFT_RADIUS, HEAD_LENGTH, HEAD_RADIUS))
        commands = []
        for i, name in enumerate(self._forces):
            material = mg.MeshPhongMaterial(color=force_color(name, i))
            parts = (("shaft", mg.Cylinder(1.0, r), _along_z(0.5)),
                     ("head", mg.Cylinder(h, radiusTop=0.0, radiusBottom=rh), _along_z(0.5 * h)))
            for part, geometry, matrix in parts:
                commands.append({"type": "set_object", "path": f"{self.path(name)}/{part}",
                                 "object": lowered_mesh(geometry, material, matrix)})
        return commands

    def states(self, i: int) -> tuple[dict[str, Array], dict[str, bool]]:
        """Node poses (4x4 [m]) and arrow-group visibility at sample ``i``."""
        head = HEAD_LENGTH * self._size
        poses, visible = {}, {}
        for name, (points, vectors) in self._forces.items():
            p, f = points[i], vectors[i]
            magnitude = float(np.linalg.norm(f))
            shown = bool(np.all(np.isfinite(p)) and np.isfinite(magnitude)
                         and magnitude > self._threshold)
            group = np.eye(4)
            if np.all(np.isfinite(p)):
                group[:3, 3] = p  # a hidden arrow stays at its point: no sliding in animations
            shaft = max(magnitude * self.scale - head, MIN_SHAFT) if shown else MIN_SHAFT
            if shown:
                group[:3, :3] = pin.Quaternion.FromTwoVectors(
                    np.array([0.0, 0.0, 1.0]), f / magnitude).toRotationMatrix()
            base = self.path(name)
            poses[base] = group
            poses[f"{base}/shaft"] = np.diag([1.0, 1.0, shaft, 1.0])
            poses[f"{base}/head"] = _translation(0.0, 0.0, shaft)
            visible[base] = shown
        return poses, visible


def _translation(x: float, y: float, z: float) -> Array:
    """Homogeneous translation [m]."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _along_z(offset: float) -> Array:
    """A three.js (y-axis) cylinder turned onto +z and shifted by ``offset`` [m] along it."""
    return _translation(0.0, 0.0, offset) @ Y_TO_Z


PLANE_PATH = f"{SCENE_ROOT}/contact_plane"
PLANE_COLOR = 0x8C8C8C
PLANE_OPACITY = 0.35
PLANE_SIZE = 1.5  # edge of the drawn contact plane, in scene sizes
PLANE_THICKNESS = 0.002  # [m]
CAMERA_SAMPLES = 60  # configurations of the trajectory the camera framing looks at


def plane_command(point: Array, normal: Array, size: float) -> list[Command]:
    """A translucent square slab drawing the contact plane through ``point`` [m], normal n."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    pose = np.eye(4)
    pose[:3, :3] = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), n).toRotationMatrix()
    pose[:3, 3] = np.asarray(point, dtype=float) - 0.5 * PLANE_THICKNESS * n
    edge = PLANE_SIZE * size
    material = mg.MeshPhongMaterial(color=PLANE_COLOR, opacity=PLANE_OPACITY, transparent=True,
                                    depthWrite=False)
    return [{"type": "set_object", "path": PLANE_PATH,
             "object": lowered_mesh(mg.Box([edge, edge, PLANE_THICKNESS]), material)},
            set_transform(PLANE_PATH, pose)]


class Playback:
    """A recorded trajectory bound to a scene, as meshcat commands.

    Args:
        scene: the robot's scene.
        t, q, q_ghost, forces: as in :func:`check_trajectory`.
        plane: (point [m], normal) of the contact plane to draw, or None.
    """

    def __init__(self, scene: RobotScene, t: np.ndarray, q: np.ndarray, *,
                 q_ghost: np.ndarray | None = None, forces: ForceMap | None = None,
                 plane: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        self.scene = scene
        self.t, self.q, self.q_ghost, forces = check_trajectory(scene.robot.nq, t, q, q_ghost,
                                                                forces)
        self.arrows = ForceArrows(forces, scene.size)
        self.plane = None if plane is None else (np.asarray(plane[0], dtype=float),
                                                 np.asarray(plane[1], dtype=float))

    def setup_commands(self) -> list[Command]:
        """Objects (arm, ghost, arrows, contact plane), camera and the first frame."""
        commands = self.scene.object_commands()
        if self.q_ghost is not None:
            commands += self.scene.object_commands(ghost=True)
        commands += self.arrows.object_commands()
        if self.plane is not None:
            commands += plane_command(*self.plane, self.scene.size)
        return commands + self.camera_commands() + self.frame_commands(0)

    def camera_commands(self) -> list[Command]:
        """Camera framing every pose of the trajectory (``CAMERA_SAMPLES`` of them)."""
        picks = np.unique(np.linspace(0, self.t.size - 1, CAMERA_SAMPLES).astype(int))
        extra = self.plane[0][None, :] if self.plane is not None else None
        return self.scene.camera_commands(self.q[picks], extra)

    def states(self, i: int) -> tuple[dict[str, Array], dict[str, bool]]:
        """Pose of every node (4x4 [m]) and visibility of the arrows at sample ``i``."""
        poses = dict(zip(self.scene.paths, self.scene.placements(self.q[i])))
        if self.q_ghost is not None:
            poses.update(zip(self.scene.ghost_paths, self.scene.placements(self.q_ghost[i])))
        arrow_poses, visible = self.arrows.states(i)
        poses.update(arrow_poses)
        return poses, visible

    def frame_commands(self, i: int) -> list[Command]:
        """``set_transform`` / ``set_property`` commands showing sample ``i``."""
        poses, visible = self.states(i)
        return [set_transform(path, T) for path, T in poses.items()] + \
            [set_property(path, "visible", shown) for path, shown in visible.items()]

    def animation_command(self, indices: NDArray, *, loop: bool = True) -> Command:
        """One meshcat ``set_animation`` command playing the given samples at real time.

        Key times are the samples' times from the first one [s]; three.js interpolates
        positions linearly and orientations by slerp between keys. Playback starts at once
        and, with ``loop``, repeats forever.
        """
        times = [float(self.t[i] - self.t[indices[0]]) for i in indices]
        frames = [self.states(int(i)) for i in indices]
        tracks: dict[str, list[dict]] = {}
        for path in frames[0][0]:
            matrices = np.array([poses[path] for poses, _ in frames])
            tracks[path] = _transform_tracks(times, matrices)
        for path in frames[0][1]:
            tracks.setdefault(path, []).append(_track("visible", "boolean", times,
                                                      [vis[path] for _, vis in frames]))
        clips = [{"path": path, "clip": {"fps": 1.0, "name": "default", "tracks": t}}
                 for path, t in tracks.items()]
        return {"type": "set_animation", "path": "", "animations": clips,
                "options": {"play": True, "repetitions": float("inf") if loop else 1}}


def _track(prop: str, kind: str, times: list[float], values: list) -> dict:
    """A three.js keyframe track of property ``prop`` (``kind``: vector3, quaternion...)."""
    return {"name": f".{prop}", "type": kind,
            "keys": [{"time": time, "value": value} for time, value in zip(times, values)]}


def _transform_tracks(times: list[float], matrices: Array) -> list[dict]:
    """Position and quaternion tracks of rigid poses, plus a scale track if any is scaled.

    Args:
        times: key times [s].
        matrices: poses, shape (K, 4, 4), rotation part = rotation * diag(scale).
    """
    scales = np.linalg.norm(matrices[:, :3, :3], axis=1)
    rotations = matrices[:, :3, :3] / scales[:, None, :]
    positions = [[float(x) for x in T[:3, 3]] for T in matrices]
    quaternions = [[float(x) for x in pin.Quaternion(R).coeffs()] for R in rotations]
    tracks = [_track("position", "vector3", times, positions),
              _track("quaternion", "quaternion", times, quaternions)]
    if not np.allclose(scales, 1.0):
        tracks.append(_track("scale", "vector3", times, [[float(x) for x in s] for s in scales]))
    return tracks

