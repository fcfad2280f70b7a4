"""MuJoCo as the plant: cross-checks against the Pinocchio plant and the mapped contact."""

from __future__ import annotations

import sys

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time import load_robot
from arbitrary_time.cli import main
from arbitrary_time.config import SimulationConfig
from arbitrary_time.environments import make_environment
from arbitrary_time.exceptions import (
    EXIT_BAD_INPUT,
    ConfigError,
    ModelLoadError,
    SimulationDiverged,
)
from arbitrary_time.integrators import Plant
from arbitrary_time.plant_model import JointFriction, PlantParams, build_plant
from arbitrary_time.robots import ROBOTS
from arbitrary_time.simulation import build_simulator, simulate

mujoco = pytest.importorskip("mujoco")
from arbitrary_time.mujoco_plant import (  # noqa: E402
    MujocoPlant,
    contact_solref,
    urdf_for_mujoco,
)

MJ = PlantParams(engine="mujoco")
H = 1e-4  # [s] the plant step of every comparison
#: RK4 against RK4 at H over 0.2 s under a held 0.9 G(q0): both integrate the same ODE with
#: the same stages, so they differ by round-off in M, C, G (measured: at most 1e-14 rad, on
#: kinova; 1e-16 on most arms)
FREE_SPACE_ATOL = 1e-12  # [rad]


def _pair(robot: str, env: str = "none", env_params=None, params: PlantParams = MJ):
    model = load_robot(robot)
    environment = make_environment(env, model, env_params)
    return (model, Plant(model, environment, "rk4", H),
            MujocoPlant(model, environment, "rk4", H, None, params))


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_free_space_agrees_with_the_pinocchio_plant(robot):
    """Open loop, 0.2 s from home + 0.3 rad under a held 0.9 G(q0): every registered arm."""
    model, ours, theirs = _pair(robot)
    q0 = model.integrate(model.home(), np.full(model.nv, 0.3))
    tau = 0.9 * pin.computeGeneralizedGravity(model.model, model.model.createData(), q0)
    q_a, dq_a = q0.copy(), np.zeros(model.nv)
    q_b, dq_b = q0.copy(), np.zeros(model.nv)
    out = np.zeros(model.nv)
    worst = 0.0
    for k in range(2000):
        ours.step(k * H, q_a, dq_a, tau, 1)
        theirs.single_step(k * H, q_b, dq_b, tau, H, (k + 1) * H, out)
        worst = max(worst, float(np.abs(model.difference(q_a, q_b)).max()))
    assert np.abs(dq_a).max() > 0.1  # it moved
    assert worst < FREE_SPACE_ATOL, f"{robot}: max |q_pin - q_mj| = {worst:.3g} rad"


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_mass_matrix_and_bias_agree_at_random_states(robot, rng):
    model, _, plant = _pair(robot)
    m, d = plant.m, plant.d
    data = model.model.createData()
    for _ in range(5):
        q = model.random_configuration(rng)
        v = rng.uniform(-1.0, 1.0, model.nv)
        plant._load(q, v)
        mujoco.mj_forward(m, d)
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(model.model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        perm = plant._v_mj[np.argsort(plant._v_pin)]
        scale = max(1.0, float(np.abs(M_pin).max()))
        np.testing.assert_allclose(M[np.ix_(perm, perm)], M_pin, atol=1e-12 * scale)
        bias = pin.nonLinearEffects(model.model, data, q, v)
        np.testing.assert_allclose(d.qfrc_bias[perm], bias,
                                   atol=1e-11 * max(1.0, float(np.abs(bias).max())))


def test_paper_two_link_closed_loop_matches():
    """The paper's experiment (joint spring per RK4 stage through MuJoCo's passive callback)."""
    from arbitrary_time.paper.experiments import paper_config

    cfg = paper_config(0.5)
    a = simulate(cfg)
    b = simulate(cfg.replace(plant={"engine": "mujoco"}))
    assert np.abs(a["q"] - b["q"]).max() < 1e-10
    assert np.abs(a["tau_ext"] - b["tau_ext"]).max() < 1e-9
    engine = b.metadata["plant"]["engine"]
    assert engine["integrator"] == "RK4" and engine["timestep"] == cfg.control_period


@pytest.mark.parametrize("integrator", ["rk4", "semi_implicit_euler"])
def test_substeps_and_integrators_match(integrator):
    """Two plant steps per control period; MuJoCo's Euler is semi-implicit, like ours."""
    from arbitrary_time.paper.experiments import paper_config

    cfg = paper_config(0.1).replace(plant_step=5e-5, integrator=integrator)
    a = simulate(cfg)
    b = simulate(cfg.replace(plant={"engine": "mujoco"}))
    assert np.abs(a["q"] - b["q"]).max() < 1e-12
    assert b.metadata["plant"]["engine"]["timestep"] == 5e-5
    assert b.metadata["plant"]["engine"]["integrator"] == \
        {"rk4": "RK4", "semi_implicit_euler": "Euler"}[integrator]


def test_mass_scale_and_payload_reach_the_mujoco_model(panda, rng):
    params = PlantParams(engine="mujoco", mass_scale=(1.3,), payload_mass=1.5)
    plant_model, _ = build_plant(panda, params)
    env = make_environment("none", plant_model)
    plant = MujocoPlant(plant_model, env, "rk4", H, None, params)
    q = panda.random_configuration(rng)
    plant._load(q, np.zeros(panda.nv))
    mujoco.mj_forward(plant.m, plant.d)
    M = np.zeros((panda.nv, panda.nv))
    mujoco.mj_fullM(plant.m, plant.d, M)
    M_plant = pin.crba(plant_model.model, plant_model.model.createData(), q)
    M_plant = np.triu(M_plant) + np.triu(M_plant, 1).T
    np.testing.assert_allclose(M, M_plant, atol=1e-12)
    M_nominal = pin.crba(panda.model, panda.model.createData(), q)
    assert np.abs(M - np.triu(M_nominal) - np.triu(M_nominal, 1).T).max() > 1e-2


def test_joint_friction_and_urdf_damping_are_mujoco_damping(panda):
    params = PlantParams(engine="mujoco", viscous_friction=(0.5,), coulomb_friction=(0.2,),
                         damping="urdf")
    plant_model, friction = build_plant(panda, params)
    assert friction is not None
    plant = MujocoPlant(plant_model, make_environment("none", plant_model), "rk4", H,
                        friction, params)
    info = plant.describe()
    urdf = np.asarray(plant_model.model.damping)
    assert np.any(urdf > 0)  # the Panda's URDF gives <dynamics damping>
    np.testing.assert_allclose(info["damping"], 0.5 + urdf)
    np.testing.assert_allclose(info["frictionloss"],
                               0.2 + np.asarray(plant_model.model.friction))
    bare = MujocoPlant(panda, make_environment("none", panda), "rk4", H, None, MJ)
    assert not np.any(bare.describe()["damping"])  # damping = "none": the URDF's is dropped


def test_an_mjcf_plant_is_matched_by_joint_name(tmp_path):
    """MuJoCo's own MJCF of the 2-link arm, with armature: honoured and recorded."""
    model = load_robot("twolink")
    spec = mujoco.MjSpec.from_string(urdf_for_mujoco(model))
    spec.compile()
    path = tmp_path / "twolink.xml"
    text = spec.to_xml().replace('<joint name="joint2"',
                                    '<joint name="joint2" armature="0.05"')
    path.write_text(text)
    params = PlantParams(engine="mujoco", mjcf=str(path))
    plant = MujocoPlant(model, make_environment("none", model), "rk4", H, None, params)
    info = plant.describe()
    assert info["armature"] == [0.0, 0.05] and info["source"] == str(path)
    M = np.zeros((2, 2))
    plant._load(model.home(), np.zeros(2))
    mujoco.mj_forward(plant.m, plant.d)
    mujoco.mj_fullM(plant.m, plant.d, M)
    M_pin = pin.crba(model.model, model.model.createData(), model.home())
    np.testing.assert_allclose(M - np.triu(M_pin) - np.triu(M_pin, 1).T,
                               np.diag([0.0, 0.05]), atol=1e-6)  # to_xml: 7 digits
    wrong = tmp_path / "wrong.xml"
    wrong.write_text(text.replace('name="joint2"', 'name="elbow"'))
    with pytest.raises(ConfigError, match="elbow"):
        MujocoPlant(model, make_environment("none", model), "rk4", H, None,
                    PlantParams(engine="mujoco", mjcf=str(wrong)))


def _press_plant(friction: float = 0.0, depth: float = 0.0):
    """The Panda at home with the contact plane ``depth`` above its tool (the tool inside)."""
    model = load_robot("panda")
    env = make_environment("contact", model, {"kind": "plane", "offset": -depth,
                                              "stiffness": 5000.0, "damping": 300.0})
    params = PlantParams(engine="mujoco", contact_friction=friction)
    joint_damping = JointFriction(np.full(model.nv, 5.0), np.zeros(model.nv), 1e-3)
    return model, env, MujocoPlant(model, env, "rk4", H, joint_damping, params)


def _press_torque(model, env, q, force):
    """G(q) − Jᵀ F n: gravity held and the tool pressed into the plane with ``force`` [N]."""
    data = model.model.createData()
    J = pin.computeFrameJacobian(model.model, data, q, env.frame_id, pin.LOCAL_WORLD_ALIGNED)
    return pin.computeGeneralizedGravity(model.model, data, q) - J[:3].T @ (force * env.normal)


def test_static_press_is_an_equilibrium_at_the_mapped_penetration():
    r"""At rest δ deep under τ = G − Jᵀ(K δ) n: MuJoCo's q̈ is 0 and f_n = K δ.

    MuJoCo's soft contact at rest gives f_n = k δ / R (paper-notes §15); the mapping
    k = K (1 − d) Â0 makes that K δ, so the analytic press is MuJoCo's equilibrium.
    """
    depth = 1e-3  # [m]
    model, env, plant = _press_plant(depth=depth)
    K = env.params.stiffness
    q, dq = model.home(), np.zeros(model.nv)
    plant._load(q, dq)
    plant.d.qfrc_applied[:] = _press_torque(model, env, q, K * depth)
    mujoco.mj_forward(plant.m, plant.d)
    out = np.zeros(model.nv)
    plant.contact_torque(out)
    assert plant.signals["f_normal"][0] == pytest.approx(K * depth, rel=1e-9)
    assert np.abs(plant.d.qacc).max() < 1e-8


def test_static_press_settles_to_the_mapped_penetration():
    """From touching at rest, pressed with 10 N: after 0.5 s the depth is F/K within 0.3 %
    (measured 0.10 %: the arm's slowest mode, damped by the joints' 5 N m s/rad, is still
    decaying; the equilibrium itself is exact, see the test above).
    """
    model, env, plant = _press_plant()
    q, dq = model.home(), np.zeros(model.nv)
    F = 10.0
    out = np.zeros(model.nv)
    for k in range(5000):
        plant.single_step(k * H, q, dq, _press_torque(model, env, q, F), H, (k + 1) * H, out)
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, q)
    depth = float((env.point - data.oMf[env.frame_id].translation) @ env.normal)
    assert plant.signals["f_normal"][0] == pytest.approx(F, rel=3e-3)
    assert depth == pytest.approx(F / env.params.stiffness, rel=3e-3)


def test_contact_torque_is_mujocos_constraint_force():
    """Σ J_cᵀ f_c (mj_contactForce, mj_jac) equals qfrc_constraint when contact is the only
    constraint, with friction while the tool slides.
    """
    model, env, plant = _press_plant(friction=0.5)
    q = model.home()
    dq = np.zeros(model.nv)
    dq[0] = 0.5  # the tool slides sideways
    tau = _press_torque(model, env, q, 20.0)
    out = np.zeros(model.nv)
    for k in range(50):
        plant.single_step(k * H, q, dq, tau, H, (k + 1) * H, out)
    assert plant.d.ncon == 1 and plant.signals["f_normal"][0] > 1.0
    ft = np.linalg.norm(plant.signals["f_tangent"])
    assert ft == pytest.approx(0.5 * plant.signals["f_normal"][0], rel=1e-2)  # sliding
    np.testing.assert_allclose(out, plant.d.qfrc_constraint, atol=1e-9)


def test_solref_mapping_formula():
    k, b = contact_solref(1e4, 100.0, 0.01, 0.25)
    assert (k, b) == pytest.approx((-1e4 * 0.99 * 0.25, -100.0 * 0.99 * 0.25))


def test_press_slide_release_records_engine_forces():
    from arbitrary_time.scenarios import scenario_config

    cfg = scenario_config("press_slide_release", "twolink", 0.1)
    sim = build_simulator(cfg.replace(duration=0.2, plant={"engine": "mujoco",
                                                           "contact_friction": 0.5,
                                                           "mujoco_integrator": "implicitfast"}))
    result = sim.run()
    assert {"f_normal", "f_tangent", "f_ext"} <= set(result.arrays)
    engine = result.metadata["plant"]["engine"]
    assert engine["integrator"] == "implicitfast"
    assert engine["contact"]["friction"] == 0.5


def test_a_simulator_run_twice_gives_the_same_result():
    from arbitrary_time.scenarios import scenario_config

    cfg = scenario_config("press_slide_release", "twolink", 0.05)  # touches at 0.1-0.15 s
    sim = build_simulator(cfg.replace(duration=0.2, plant={"engine": "mujoco",
                                                           "contact_friction": 0.5}))
    a, b = sim.run(), sim.run()
    assert np.abs(a["f_normal"]).max() > 1.0
    for key in ("q", "tau_ext", "f_normal", "f_tangent"):
        np.testing.assert_array_equal(a[key], b[key])


def test_engine_keys_need_the_mujoco_engine():
    with pytest.raises(ConfigError, match="engine=mujoco"):
        build_simulator(SimulationConfig(duration=0.01, plant={"contact_friction": 0.5}))


def test_without_mujoco_the_engine_is_refused_with_the_install_command(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco raises ImportError
    code = main(["run", "--duration", "0.01", "--plant-param", "engine=mujoco"])
    assert code == EXIT_BAD_INPUT
    assert 'pip install "arbitrary-time[mujoco]"' in capsys.readouterr().err


def test_mujoco_instability_is_a_divergence_not_a_reset(tmp_path, monkeypatch):
    """MuJoCo resets the state on an acceleration above 1e10; the run must stop as diverged
    (9e9 N m: below the simulator's own 1e10 limit on the torque, above MuJoCo's on q̈).
    """
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    cfg = SimulationConfig(robot="twolink", duration=0.01, environment="torque",
                           environment_params={"torque": [9e9]}, plant={"engine": "mujoco"})
    with pytest.raises(SimulationDiverged, match="mujoco_qacc") as info:
        simulate(cfg)
    assert info.value.result is not None and info.value.result.status == "diverged"


def test_an_mjcf_plant_takes_the_mass_scale(tmp_path):
    model = load_robot("twolink")
    spec = mujoco.MjSpec.from_string(urdf_for_mujoco(model))
    spec.compile()
    path = tmp_path / "twolink.xml"
    path.write_text(spec.to_xml())
    params = PlantParams(engine="mujoco", mjcf=str(path), mass_scale=(1.2, 0.7))
    plant = MujocoPlant(model, make_environment("none", model), "rk4", H, None, params)
    q = np.array([0.3, -0.8])
    plant._load(q, np.zeros(2))
    mujoco.mj_forward(plant.m, plant.d)
    M = np.zeros((2, 2))
    mujoco.mj_fullM(plant.m, plant.d, M)
    scaled, _ = build_plant(model, PlantParams(mass_scale=(1.2, 0.7)))
    M_pin = pin.crba(scaled.model, scaled.model.createData(), q)
    np.testing.assert_allclose(M, np.triu(M_pin) + np.triu(M_pin, 1).T, atol=1e-6)


def test_our_plane_law_on_mujocos_dynamics_agrees_with_the_pinocchio_plant():
    """``contact = "environment"``: the Kelvin-Voigt plane as a passive force per stage."""
    params = PlantParams(engine="mujoco", contact="environment")
    model, ours, theirs = _pair("panda", "contact", {"kind": "plane", "offset": -2e-3},
                                params)
    assert not theirs.engine_contact
    q_a, dq_a = model.home(), np.zeros(model.nv)
    q_b, dq_b = model.home(), np.zeros(model.nv)
    tau = pin.computeGeneralizedGravity(model.model, model.model.createData(), model.home())
    out_a, out_b = np.zeros(model.nv), np.zeros(model.nv)
    peak, worst = 0.0, 0.0
    for k in range(300):  # 30 ms: pushed out of the plane from 2 mm deep
        ours.step(k * H, q_a, dq_a, tau, 1)
        theirs.single_step(k * H, q_b, dq_b, tau, H, (k + 1) * H, out_b)
        ours.environment.torque((k + 1) * H, q_a, dq_a, out_a)
        peak = max(peak, float(np.abs(out_a).max()))
        worst = max(worst, float(np.abs(out_a - out_b).max()))
        assert np.abs(q_a - q_b).max() < 1e-12
    assert peak > 0.5  # in contact (2 N at 1 kN/m)
    assert worst < 1e-9


def test_a_missing_or_broken_mjcf_is_a_clear_error(tmp_path):
    model = load_robot("twolink")
    env = make_environment("none", model)
    with pytest.raises(ConfigError, match="not found"):
        MujocoPlant(model, env, "rk4", H, None,
                    PlantParams(engine="mujoco", mjcf=str(tmp_path / "none.xml")))
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelLoadError, match="MuJoCo cannot"):
        MujocoPlant(model, env, "rk4", H, None, PlantParams(engine="mujoco", mjcf=str(broken)))
