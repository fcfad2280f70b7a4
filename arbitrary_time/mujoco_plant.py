r"""MuJoCo as the plant (extension): the arm compiled from the same URDF, or a user MJCF, stepped
by MuJoCo; the observer, admittance and controller keep the Pinocchio model.

The plant has the interface of :class:`arbitrary_time.integrators.Plant` (``single_step``,
``step``, ``dt``, ``provides_tau_ext``), so the simulator's loop is unchanged:

* **Bodies.** From a URDF, every moving body's mass, centre of mass and inertia are those of
  the plant's Pinocchio model (after ``[plant]`` mass_scale, inertia_scale, com_offset and
  payload), written into MuJoCo's compiled model; an MJCF keeps its own, scaled by the same
  keys. The plant's joint friction enters as MuJoCo's ``dof_damping`` (viscous b) and
  ``dof_frictionloss`` (MuJoCo's dry friction, a constraint, not the tanh of the Pinocchio
  plant); an MJCF's armature, damping and frictionloss are kept and added to.
* **Environment.** A plane contact (``contact`` kind ``plane``) becomes MuJoCo geometry: an
  infinite plane and a sphere of ``tool_radius`` at the contact frame, the plane shifted by
  the radius along -n so the frame's depth is the sphere's. Kelvin–Voigt stiffness K [N/m] and
  damping C [N s/m] are mapped to ``solref = (-K (1-d) Â0, -C (1-d) Â0)`` with constant
  impedance ``solimp = (d, d, ...)``, Â0 the tool body's translational inverse weight at
  qpos0 (paper-notes §15). Any other environment is evaluated at every integrator stage and
  added to ``qfrc_passive`` (MuJoCo's passive-force callback).
* **True external torque.** With engine contact,
  :math:`\tau_{ext} = \sum_c J_c^T(p_c)\, f_c` over the tool's contacts, f_c from
  ``mj_contactForce`` rotated to world axes and J_c from ``mj_jac`` at the contact point,
  evaluated at the state after each step with the torque held (MuJoCo's soft contact force
  depends on the applied torque, not on the state alone). The normal force and the tangential
  (friction) force are recorded as ``f_normal`` [N] and ``f_tangent`` [N, world axes].
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pinocchio as pin

from .environments import EndEffectorContact, Environment
from .exceptions import ConfigError, ModelLoadError, SimulationDiverged
from .model import RobotModel
from .plant_model import JointFriction, PlantParams
from .signals import Signals

INSTALL_HINT = 'pip install "arbitrary-time[mujoco]"'
INTEGRATOR_NAMES = {"rk4": "RK4", "euler": "Euler", "implicit": "implicit",
                    "implicitfast": "implicitfast"}
FROM_RUN_INTEGRATOR = {"rk4": "rk4", "semi_implicit_euler": "euler"}
#: the plant inside mj_step, for MuJoCo's process-wide passive callback (set only then)
_ACTIVE: list["MujocoPlant | None"] = [None]


def import_mujoco() -> Any:
    """The ``mujoco`` module.

    Raises:
        ConfigError: MuJoCo is not installed (exit code 3); the message gives the command.
    """
    try:
        import mujoco
    except ImportError as exc:
        raise ConfigError(f"engine = 'mujoco' needs MuJoCo, which is not installed "
                          f"({exc}); install it with: {INSTALL_HINT}", "plant.engine") from exc
    return mujoco


def _passive(m: Any, d: Any) -> None:
    """MuJoCo's passive-force callback: the active plant's environment torque."""
    plant = _ACTIVE[0]
    if plant is not None and d is plant.d:
        plant.add_environment(d)


# --- the model -------------------------------------------------------------------------------
def urdf_for_mujoco(robot: RobotModel) -> str:
    """The robot's URDF with what MuJoCo must not read removed: geometry (the plant adds its
    own), <dynamics> (joint friction is set from ``[plant]``), <limit> (the plant has no joint
    limits, as the Pinocchio plant), transmissions; locked joints welded at 0 (their neutral,
    where Pinocchio locks them).
    """
    import xml.etree.ElementTree as ET

    if robot.urdf_path is not None:
        from .files import read_text_bounded
        from .urdf_validation import MAX_FILE_BYTES

        text = read_text_bounded(robot.urdf_path, MAX_FILE_BYTES, "URDF", ModelLoadError)
    elif robot.urdf_text is not None:
        text = robot.urdf_text
    else:
        raise ConfigError("engine = 'mujoco' needs a URDF (this robot came from a "
                          "pinocchio.Model); give [plant] mjcf = PATH", "plant.engine")
    root = ET.fromstring(text)
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for e in link.findall(tag):
                link.remove(e)
    for joint in root.iter("joint"):
        for tag in ("dynamics", "limit", "safety_controller", "mimic", "calibration"):
            for e in joint.findall(tag):
                joint.remove(e)
        if joint.get("name") in robot.locked_joints:
            joint.set("type", "fixed")
            for e in joint.findall("axis"):
                joint.remove(e)
    for tag in ("transmission", "gazebo"):
        for e in root.findall(tag):
            root.remove(e)
    extra = ET.SubElement(root, "mujoco")
    ET.SubElement(extra, "compiler", discardvisual="true", balanceinertia="false",
                  fusestatic="true")
    return ET.tostring(root, encoding="unicode")


def contact_solref(stiffness: float, damping: float, impedance: float,
                   invweight: float) -> tuple[float, float]:
    r"""MuJoCo's direct ``solref = (-k, -b)`` of a Kelvin–Voigt contact (paper-notes §15).

    With constant impedance d and the normal row's regulariser
    :math:`R = \frac{1-d}{d}\hat A_0` (:math:`\hat A_0` = ``invweight``, the tool body's
    translational inverse weight at qpos0 [1/kg]), MuJoCo's normal force is
    :math:`f = K\delta + C\dot\delta - \ddot x_n / R` when
    :math:`k = K(1-d)\hat A_0` and :math:`b = C(1-d)\hat A_0`.

    Args:
        stiffness: K [N/m].
        damping: C [N s/m].
        impedance: d in (0, 1).
        invweight: Â0 [1/kg].

    Returns:
        (solref[0], solref[1]) = (-k, -b).
    """
    scale = (1.0 - impedance) * invweight
    return -stiffness * scale, -damping * scale


def _engine_plane(environment: Environment, params: PlantParams) -> bool:
    """True when the environment's plane goes into MuJoCo's scene."""
    if not (isinstance(environment, EndEffectorContact) and environment.params.kind == "plane"
            and params.contact == "engine"):
        return False
    if environment.params.law != "kelvin_voigt":
        raise ConfigError(f"the plane's law {environment.params.law!r} has no MuJoCo "
                          f"counterpart here (Kelvin-Voigt is mapped to solref/solimp); use "
                          f"--plant-param contact=environment", "plant.contact")
    return True


def _inertia_into(m: Any, body: int, inertia: pin.Inertia) -> None:
    """Write a Pinocchio inertia (body frame) into MuJoCo's principal-axes form."""
    mujoco = import_mujoco()
    values, axes = np.linalg.eigh(np.asarray(inertia.inertia, dtype=float))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).ravel())
    m.body_mass[body] = inertia.mass
    m.body_ipos[body] = inertia.lever
    m.body_inertia[body] = np.maximum(values, 0.0)
    m.body_iquat[body] = quat


def _body_inertia(m: Any, body: int) -> pin.Inertia:
    """MuJoCo's body inertia as a Pinocchio inertia in the body frame."""
    mujoco = import_mujoco()
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, m.body_iquat[body])
    R = flat.reshape(3, 3)
    return pin.Inertia(float(m.body_mass[body]), m.body_ipos[body].copy(),
                       R @ np.diag(m.body_inertia[body]) @ R.T)


class MujocoPlant:
    """The simulated arm stepped by MuJoCo (see the module docstring).

    Args:
        plant_model: the plant's Pinocchio model (its inertias are the URDF plant's truth).
        environment: the true environment (a plane may become MuJoCo geometry).
        method: the run's integrator (``rk4`` or ``semi_implicit_euler``), used unless
            ``params.mujoco_integrator`` names one of MuJoCo's.
        dt: plant step [s] (MuJoCo's ``opt.timestep``).
        friction: the plant's joint friction (viscous -> dof_damping, Coulomb ->
            dof_frictionloss).
        params: the ``[plant]`` section.

    Raises:
        ConfigError: MuJoCo missing (with the install command), joints that do not match,
            an unsupported combination.
    """

    provides_tau_ext = True

    def __init__(self, plant_model: RobotModel, environment: Environment, method: str,
                 dt: float, friction: JointFriction | None, params: PlantParams) -> None:
        mujoco = import_mujoco()
        self._mj = mujoco
        self.model = plant_model
        self.environment = environment
        self.params = params
        self.dt = float(dt)
        integrator = params.mujoco_integrator or FROM_RUN_INTEGRATOR[method]
        self.method = f"mujoco:{integrator}"
        if plant_model.mimic_joints:
            raise ConfigError("engine = 'mujoco' does not take mimic joints", "plant.engine")
        if params.mjcf and params.payload_mass > 0:
            raise ConfigError("a payload on an MJCF plant is not supported: add the payload "
                              "body to the MJCF", "plant.payload_mass")
        self.engine_contact = _engine_plane(environment, params)
        spec = self._spec()
        m0 = self._compile(spec)
        self._tool_body = ""
        if self.engine_contact:
            frame = plant_model.model.frames[environment.frame_id]  # type: ignore[attr-defined]
            joint = plant_model.model.names[frame.parentJoint]
            self._tool_body = m0.body(int(m0.joint(joint).bodyid[0])).name
            self._add_contact_geometry(spec)
        m = self._compile(spec)
        self.m, self.d = m, mujoco.MjData(m)
        self._map_joints()
        self._set_options(integrator)
        self._set_bodies(friction)
        mujoco.mj_setConst(m, self.d)
        if self.engine_contact:
            self._place_contact()
        self._callback = not self.engine_contact and environment.name != "none"
        nv = plant_model.nv
        self._q_stage = plant_model.home().copy()
        self._dq_stage = np.zeros(nv)
        self._tau_env = np.zeros(nv)
        self._jacp = np.zeros((3, m.nv))
        self._f6 = np.zeros(6)
        self.signals = Signals([("f_normal", 1, True), ("f_tangent", 3, True)]) \
            if self.engine_contact else None
        #: MuJoCo's instability warnings: it resets the state instead of failing, so a
        #: nonzero count is turned into SimulationDiverged
        self._bad = tuple((name, self.d.warning[int(getattr(mujoco.mjtWarning,
                                                            f"mjWARN_BAD{name.upper()}"))])
                          for name in ("qacc", "qvel", "qpos"))

    # --- construction ------------------------------------------------------------------------
    def _compile(self, spec: Any) -> Any:
        try:
            return spec.compile()
        except ValueError as exc:  # the compiler's message
            raise ModelLoadError(f"MuJoCo cannot compile the plant: {exc}",
                                 self.params.mjcf or "plant") from exc

    def _spec(self) -> Any:
        mujoco, params = self._mj, self.params
        path = Path(params.mjcf).expanduser()
        if params.mjcf and not path.is_file():
            raise ConfigError(f"MJCF file {str(path)!r} not found", "plant.mjcf")
        try:
            if params.mjcf:
                spec = mujoco.MjSpec.from_file(str(path))
            else:
                spec = mujoco.MjSpec.from_string(urdf_for_mujoco(self.model))
        except ValueError as exc:
            raise ModelLoadError(f"MuJoCo cannot read the plant: {exc}",
                                 params.mjcf or "plant") from exc
        for geom in spec.geoms:  # the plant's own geometry never collides
            geom.contype = 0
            geom.conaffinity = 0
        return spec

    def _add_contact_geometry(self, spec: Any) -> None:
        mujoco, p = self._mj, self.params
        env: Any = self.environment.params
        body = spec.body(self._tool_body)
        body.add_geom(name="atc_tool", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                      size=[p.tool_radius, 0, 0], contype=0, conaffinity=0, density=0.0)
        spec.worldbody.add_geom(name="atc_surface", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                size=[1.0, 1.0, 0.01], contype=0, conaffinity=0)
        # the one contact there is: an explicit pair (its own solref for the friction rows)
        spec.add_pair(name="atc_contact", geomname1="atc_surface", geomname2="atc_tool",
                      condim=3, friction=[p.contact_friction, p.contact_friction, 0.0, 0.0,
                                          0.0],
                      solimp=[p.contact_impedance, p.contact_impedance, 0.001, 0.5, 2.0],
                      margin=0.0, gap=0.0)
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = p.contact_impratio
        self._surface = (float(env.stiffness), float(env.damping))

    def _map_joints(self) -> None:
        """Index maps between Pinocchio's (q, v) and MuJoCo's (qpos, qvel), matched by name."""
        m, model = self.m, self.model
        names = [m.joint(i).name for i in range(m.njnt)]
        wanted = list(model.joint_names)
        if sorted(names) != sorted(wanted):
            extra = sorted(set(names) - set(wanted))
            missing = sorted(set(wanted) - set(names))
            raise ConfigError(f"the MuJoCo plant's joints do not match the model's by name "
                              f"(only in MuJoCo: {extra}; only in the model: {missing})",
                              "plant.mjcf")
        q_pin: list[int] = []
        q_mj: list[int] = []
        c_pin: list[int] = []
        c_mj: list[int] = []
        v_pin: list[int] = []
        v_mj: list[int] = []
        for jid, name in enumerate(wanted, start=1):
            pj = model.model.joints[model.model.getJointId(name)]
            mj = m.joint(name)
            if int(mj.type[0]) not in (self._mj.mjtJoint.mjJNT_HINGE,
                                       self._mj.mjtJoint.mjJNT_SLIDE):
                raise ConfigError(f"joint {name!r} of the MuJoCo plant is not a hinge or "
                                  f"slide", "plant.mjcf")
            (c_pin if pj.nq == 2 else q_pin).append(pj.idx_q)
            (c_mj if pj.nq == 2 else q_mj).append(int(mj.qposadr[0]))
            v_pin.append(pj.idx_v)
            v_mj.append(int(mj.dofadr[0]))
        def index(values: list[int]) -> np.ndarray:
            return np.array(values, dtype=np.int64)

        self._q_pin, self._q_mj = index(q_pin), index(q_mj)
        self._c_pin, self._c_mj = index(c_pin), index(c_mj)
        self._v_pin, self._v_mj = index(v_pin), index(v_mj)
        n = model.nv
        self._identity = (not c_pin and np.array_equal(self._q_pin, np.arange(n))
                          and np.array_equal(self._q_mj, np.arange(n))
                          and np.array_equal(self._v_pin, self._v_mj))
        #: MuJoCo body of each Pinocchio joint, in the model's joint order
        self._bodies = [int(m.joint(name).bodyid[0]) for name in wanted]

    def _set_options(self, integrator: str) -> None:
        mujoco, m = self._mj, self.m
        m.opt.timestep = self.dt
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
        m.opt.gravity[:] = (0.0, 0.0, -self.model.gravity)
        # no joint limits (as the Pinocchio plant); an MJCF's actuators stay idle (τ is the
        # controller's, applied as qfrc_applied)
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_LIMIT
        m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
        if not self.engine_contact:
            m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT

    def _set_bodies(self, friction: JointFriction | None) -> None:
        """Inertias from the plant's Pinocchio model (URDF) or scaled (MJCF); joint friction."""
        m, p = self.m, self.params
        pm = self.model.model
        if p.mjcf:
            from .plant_model import scaled_inertias

            inertias = scaled_inertias([_body_inertia(m, b) for b in self._bodies], p)
        else:
            m.dof_damping[:] = 0.0
            m.dof_frictionloss[:] = 0.0
            m.dof_armature[:] = 0.0
            inertias = [pm.inertias[pm.getJointId(n)] for n in self.model.joint_names]
            for b in range(1, m.nbody):  # bodies with no joint of their own carry nothing
                if m.body_jntnum[b] == 0 and m.body_parentid[b] != 0:
                    m.body_mass[b] = 0.0
                    m.body_inertia[b] = 0.0
        for body, inertia in zip(self._bodies, inertias):
            _inertia_into(m, body, inertia)
        if friction is not None:
            m.dof_damping[self._v_mj] += friction.b[self._v_pin]
            m.dof_frictionloss[self._v_mj] += friction.fc[self._v_pin]

    def _place_contact(self) -> None:
        """The tool sphere at the contact frame, the plane below it by the radius, and the
        surface's K, C mapped to solref (the tool body's Â0 known after mj_setConst).
        """
        mujoco, m, d, p = self._mj, self.m, self.d, self.params
        env: EndEffectorContact = self.environment  # type: ignore[assignment]
        home = self.model.home()
        data = self.model.model.createData()
        pin.framesForwardKinematics(self.model.model, data, home)
        x_frame = data.oMf[env.frame_id].translation
        self._load(home, np.zeros(self.model.nv))
        mujoco.mj_kinematics(m, d)
        body = m.body(self._tool_body).id
        R = d.xmat[body].reshape(3, 3)
        sphere, plane = m.geom("atc_tool").id, m.geom("atc_surface").id
        self._sphere, self._body_id = sphere, body
        m.geom_sameframe[[sphere, plane]] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE  # placed now
        m.geom_pos[sphere] = R.T @ (x_frame - d.xpos[body])
        n = env.normal
        m.geom_pos[plane] = env.point - p.tool_radius * n
        quat = np.zeros(4)
        mujoco.mju_quatZ2Vec(quat, np.ascontiguousarray(n))
        m.geom_quat[plane] = quat
        invweight = float(m.body_invweight0[body, 0])
        K, C = self._surface
        pair = m.pair("atc_contact").id
        m.pair_solref[pair] = contact_solref(K, C, p.contact_impedance, invweight)
        m.pair_solreffriction[pair] = contact_solref(K, p.contact_friction_damping,
                                                     p.contact_impedance, invweight)
        d_imp = p.contact_impedance
        self.contact_info = {
            "geometry": f"sphere r = {p.tool_radius:g} m at frame {env.frame!r} (body "
                        f"{self._tool_body!r}); plane through point - r n",
            "stiffness": K, "damping": C, "friction": p.contact_friction,
            "impedance": d_imp, "impratio": p.contact_impratio, "cone": "elliptic",
            "friction_damping": p.contact_friction_damping,
            "solref": m.pair_solref[pair].tolist(),
            "solreffriction": m.pair_solreffriction[pair].tolist(),
            "solimp": m.pair_solimp[pair].tolist(),
            "invweight0": invweight,
            "added_mass": d_imp / ((1.0 - d_imp) * invweight)}

    # --- state transfer ----------------------------------------------------------------------
    def _load(self, q: np.ndarray, dq: np.ndarray) -> None:
        d = self.d
        if self._identity:
            d.qpos[:] = q
            d.qvel[:] = dq
            return
        d.qpos[self._q_mj] = q[self._q_pin]
        if self._c_pin.size:
            d.qpos[self._c_mj] = np.arctan2(q[self._c_pin + 1], q[self._c_pin])
        d.qvel[self._v_mj] = dq[self._v_pin]

    def _store(self, q: np.ndarray, dq: np.ndarray) -> None:
        d = self.d
        if self._identity:
            q[:] = d.qpos
            dq[:] = d.qvel
            return
        q[self._q_pin] = d.qpos[self._q_mj]
        if self._c_pin.size:
            angle = d.qpos[self._c_mj]
            q[self._c_pin] = np.cos(angle)
            q[self._c_pin + 1] = np.sin(angle)
        dq[self._v_pin] = d.qvel[self._v_mj]

    # --- the plant interface -----------------------------------------------------------------
    def reset(self) -> None:
        """A fresh run: MuJoCo's data (warm start, warning counts) and the force signals."""
        self._mj.mj_resetData(self.m, self.d)
        if self.signals is not None:
            self.signals.clear()

    def single_step(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, dt: float,
                    t_next: float, tau_ext_next: np.ndarray) -> None:
        """One MuJoCo step with τ held; then τ_ext at the new state into ``tau_ext_next``."""
        d = self.d
        self._load(q, dq)
        d.time = t
        if self._identity:
            d.qfrc_applied[:] = tau
        else:
            d.qfrc_applied[self._v_mj] = tau[self._v_pin]
        if self._callback:  # the callback is process-wide: installed for this step only
            _ACTIVE[0] = self
            self._mj.set_mjcb_passive(_passive)
            try:
                self._mj.mj_step(self.m, d)
            finally:
                self._mj.set_mjcb_passive(None)
                _ACTIVE[0] = None
        else:
            self._mj.mj_step(self.m, d)
        for name, warning in self._bad:
            if warning.number:
                raise SimulationDiverged(f"plant.mujoco_{name}", int(warning.lastinfo),
                                         int(round(t / self.dt)), t, math.inf)
        self._store(q, dq)
        self._external(t_next, q, dq, tau_ext_next)

    def step(self, t: float, q: np.ndarray, dq: np.ndarray, tau: np.ndarray, n: int,
             t_next: float | None = None, tau_ext_next: np.ndarray | None = None) -> None:
        """Advance (q, q̇) in place by n plant steps with τ held (see :meth:`single_step`)."""
        out = self._tau_env if tau_ext_next is None else tau_ext_next
        for i in range(n):
            self.single_step(t + i * self.dt, q, dq, tau, self.dt,
                             t + (i + 1) * self.dt if t_next is None or i < n - 1 else t_next,
                             out)

    def external_torque(self, t: float, q: np.ndarray, dq: np.ndarray,
                        out: np.ndarray) -> None:
        """τ_ext at (t, q, q̇) before any torque is applied (the run's first sample) [N m]."""
        if self.engine_contact:
            self._load(q, dq)
            self.d.time = t
            self.d.qfrc_applied[:] = 0.0
        self._external(t, q, dq, out)

    def _external(self, t: float, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> None:
        if not self.engine_contact:
            self.environment.torque(t, q, dq, out)
            return
        mujoco, m, d = self._mj, self.m, self.d
        d.time = t
        mujoco.mj_forward(m, d)
        self.contact_torque(out)

    def contact_torque(self, out: np.ndarray) -> None:
        r""":math:`\tau_{ext} = \sum_c J_c^T f_c` of the tool's contacts in ``d`` (after a
        forward pass) into ``out`` [N m]; the force on the tool, its normal and tangential
        parts into the signals.
        """
        mujoco, m, d = self._mj, self.m, self.d
        out[:] = 0.0
        f_world = np.zeros(3)
        f_normal, f_tangent = 0.0, np.zeros(3)
        sig = self.environment.signals
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == self._sphere:
                sign = -1.0  # the force is what geom1 exerts on geom2 along the normal
            elif c.geom2 == self._sphere:
                sign = 1.0
            else:
                continue
            mujoco.mj_contactForce(m, d, i, self._f6)
            frame = c.frame.reshape(3, 3)
            f = sign * (frame.T @ self._f6[:3])
            mujoco.mj_jac(m, d, self._jacp, None, c.pos, self._body_id)
            out[self._v_pin] += (self._jacp.T @ f)[self._v_mj]
            f_world += f
            f_normal += self._f6[0]
            f_tangent += sign * (frame[1] * self._f6[1] + frame[2] * self._f6[2])
        sig["f_ext"][:] = f_world
        sig["contact_point"][:] = d.geom_xpos[self._sphere]
        assert self.signals is not None
        self.signals["f_normal"][0] = f_normal
        self.signals["f_tangent"][:] = f_tangent

    def add_environment(self, d: Any) -> None:
        """Passive callback: τ_ext of the environment at the stage's (t, q, q̇) added to
        ``qfrc_passive``.
        """
        q, dq, buf = self._q_stage, self._dq_stage, self._tau_env
        if self._identity:
            q[:] = d.qpos
            dq[:] = d.qvel
        else:
            self._store(q, dq)
        self.environment.torque(float(d.time), q, dq, buf)
        if self._identity:
            d.qfrc_passive[:] += buf
        else:
            d.qfrc_passive[self._v_mj] += buf[self._v_pin]

    def describe(self) -> dict[str, Any]:
        """What the engine was, for the run's metadata."""
        m, names = self.m, list(self.model.joint_names)
        v = self._v_mj
        out: dict[str, Any] = {
            "engine": "mujoco", "mujoco_version": self._mj.__version__,
            "source": self.params.mjcf or "the plant's URDF (compiled by MuJoCo)",
            "integrator": INTEGRATOR_NAMES[self.method.split(":")[1]], "timestep": self.dt,
            "gravity": m.opt.gravity.tolist(),
            "joints": names, "armature": m.dof_armature[v].tolist(),
            "damping": m.dof_damping[v].tolist(),
            "frictionloss": m.dof_frictionloss[v].tolist(),
            "environment": "engine contact" if self.engine_contact else
            ("none" if not self._callback else "passive force at every stage"),
        }
        if self.engine_contact:
            out["contact"] = self.contact_info
        return out


def make_mujoco_plant(params: PlantParams) -> Callable[..., MujocoPlant]:
    """A factory ``(plant_model, environment, method, dt, friction) -> MujocoPlant``."""
    import_mujoco()  # refuse early, before anything is built

    def factory(plant_model: RobotModel, environment: Environment, method: str, dt: float,
                friction: JointFriction | None) -> MujocoPlant:
        return MujocoPlant(plant_model, environment, method, dt, friction, params)

    return factory

