"""Task space: the wrench estimate, the task-space admittance, task references, scenarios."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.controllers import TaskSpaceAdmittance, make_admittance
from arbitrary_time.exceptions import ConfigError, ParameterError
from arbitrary_time.references import make_reference
from arbitrary_time.scenarios import (
    CLEARANCE,
    SURFACE_STIFFNESS,
    TARGET_FORCE,
    press_depth,
    scenario_config,
)
from arbitrary_time.simulation import simulate
from arbitrary_time.wrench import (
    WrenchEstimator,
    dls_damping,
    dls_inverse,
    dls_inverse_into,
    wrench_from_torque,
)

H = 1e-4  # [s]


@pytest.fixture(scope="module")
def ur5():
    from arbitrary_time import load_robot

    return load_robot("ur5")


def jacobian(model, q, rows=6):
    data = model.model.createData()
    fid = model.frame_id(model.default_ee_frame())
    return pin.computeFrameJacobian(model.model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:rows]


# --- wrench estimate ---------------------------------------------------------------------------
@pytest.mark.parametrize("rows", [3, 6])
def test_wrench_of_a_static_push_is_the_applied_wrench(panda, rows):
    """τ = J^T F at a non-singular pose (σ_min > ε, no damping): F̂ = F to 1e-6."""
    q = panda.home()
    F = np.array([3.0, -2.0, 5.0, 0.4, -0.3, 0.2])[:rows]  # [N, N m]
    J = jacobian(panda, q, rows)
    assert dls_damping(J @ J.T) == 0.0
    tau = J.T @ F
    np.testing.assert_allclose(wrench_from_torque(J, tau), F, atol=1e-6)
    est = WrenchEstimator(panda, rows=rows)
    est.step(q, tau)
    np.testing.assert_allclose(est.f_hat, F, atol=1e-6)


def test_compiled_damped_inverse_matches_numpy_and_damps_singularities(twolink, panda):
    """The compiled J^# equals the numpy twin to 1e-12, also where it is damped (the stretched
    2-link arm, σ_min = 0: λ² = λ_max²), and stays bounded there.
    """
    for model, q in ((panda, panda.home()), (twolink, np.zeros(2))):
        J = np.ascontiguousarray(jacobian(model, q, 3))
        out = np.zeros((model.nv, 3))
        dls_inverse_into(J, 0.05, 0.05, out)
        np.testing.assert_allclose(out, dls_inverse(J), atol=1e-12)
    J = jacobian(twolink, np.zeros(2), 3)
    assert dls_damping(J @ J.T) == pytest.approx(0.05 ** 2)
    assert np.abs(dls_inverse(J)).max() < 1.0 / 0.05


@pytest.mark.parametrize("orientation", [False, True])
def test_task_admittance_kernels_match_their_twin(panda, orientation):
    """step_task (compiled DLS and (T2)) equals reference_step (numpy, literal) to 1e-12 over
    300 steps of a circle under a varying wrench.
    """
    ref = make_reference("circle", panda, {"radius": 0.04, "frequency": 0.5})
    params = {"orientation": orientation, "Kd": [600.0]}
    block, twin = (make_admittance("task", panda, H, params) for _ in range(2))
    t = np.arange(300) * H
    q_d = ref.sample(t[:1])[0][0]
    x_d, dx_d, ddx_d = ref.task_coordinates(t)
    for k in range(len(t)):
        f = np.array([5.0 * np.sin(30 * t[k]), 2.0, -3.0, 0.2, -0.1, 0.3])[:block.rows]
        block.step_task(q_d, x_d[k], dx_d[k], ddx_d[k], f)
        twin.reference_step(q_d, x_d[k], dx_d[k], ddx_d[k], f)
        np.testing.assert_allclose(block.signals.data, twin.signals.data, rtol=0, atol=1e-12)


def test_frame_classical_acceleration_is_jdot_qdot(panda):
    """J̇ q̇ used by (T2) equals the finite difference of J along q̇ (1e-6)."""
    adm = TaskSpaceAdmittance(panda, H)
    rng = np.random.default_rng(1)
    q, v = panda.home(), rng.normal(size=panda.nv)
    _, _, _, jdq = adm.kinematics(q, v)
    eps = 1e-6
    dJ = (jacobian(panda, q + eps * v, 3) - jacobian(panda, q - eps * v, 3)) / (2 * eps)
    np.testing.assert_allclose(jdq, dJ @ v, atol=1e-6)


# --- the task-space admittance block -------------------------------------------------------------
def run_block(model, reference, force, seconds, params=None):
    """Step the admittance alone (no plant) with F̂(t) = force(t); return its trajectory."""
    adm = make_admittance("task", model, H, params, frame=reference.frame)
    n = int(round(seconds / H))
    t = np.arange(n) * H
    q_d = reference.sample(t[:1])[0][0]
    x_d, dx_d, ddx_d = reference.task_coordinates(t)
    keys = ("q_r", "dq_r", "ddq_r", "x_r", "dx_r")
    out = {k: np.zeros((n, adm.signals[k].size)) for k in keys}
    for k in range(n):
        adm.step_task(q_d, x_d[k], dx_d[k], ddx_d[k], force(t[k]))
        for key in keys:
            out[key][k] = adm.signals[key]
    out.update(t=t, x_d=x_d, x_q=tool_positions(model, out["q_r"]))
    return adm, out


def tool_positions(model, qs):
    data = model.model.createData()
    fid = model.frame_id(model.default_ee_frame())
    x = np.zeros((len(qs), 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model.model, data, q)
        x[k] = data.oMf[fid].translation
    return x


def test_no_force_tracks_x_d(panda):
    """F̂ = 0: x_r = x_d exactly and x(q_r) follows a 6 cm line to 1e-5 m: the task error obeys
    ë + K_v ė + K_p e = 0 from e(0) = 0 in continuous time; what remains is the O(h) lag of the
    explicit Euler step of q_r (1.6e-6 m measured at h = 1e-4 s, peak speed 0.19 m/s).
    """
    ref = make_reference("line", panda, {"end": [0.05, -0.03, 0.02], "t0": 0.1,
                                         "move_time": 0.6})
    _, out = run_block(panda, ref, lambda t: np.zeros(3), 0.8)
    assert np.abs(out["x_q"] - out["x_d"]).max() < 1e-5
    assert np.abs(out["x_r"] - out["x_d"]).max() < 1e-12


def test_static_force_displaces_by_f_over_kd(ur5):
    """A constant F̂ settles x_r and x(q_r) at x_d + F / K_d (1e-6 m; K_d per axis)."""
    F = np.array([4.0, -2.0, 6.0])  # [N]
    kd = np.array([800.0, 500.0, 1200.0])  # [N/m]
    ref = make_reference("cartesian_setpoint", ur5)
    _, out = run_block(ur5, ref, lambda t: F, 1.5, {"Kd": list(kd), "Dd": [90.0]})
    np.testing.assert_allclose(out["x_q"][-1] - out["x_d"][-1], F / kd, atol=1e-6)


def test_orientation_yields_to_a_static_moment(panda):
    """orientation = true: a constant F̂ = (F, m) settles the frame at x_d + F/K_d and rotated by
    exp(m / K_rot) from its start orientation (1e-6; rotation vector in world axes).
    """
    F, m = np.array([3.0, 0.0, -2.0]), np.array([0.2, -0.1, 0.3])
    params = {"orientation": True, "Kd": [800.0], "Dd": [90.0], "Kd_rot": [20.0],
              "Dd_rot": [2.0], "Md_rot": [0.05]}
    ref = make_reference("cartesian_setpoint", panda)
    adm, out = run_block(panda, ref, lambda t: np.concatenate([F, m]), 1.5, params)
    np.testing.assert_allclose(out["x_q"][-1] - out["x_d"][-1], F / 800.0, atol=1e-6)
    data = panda.model.createData()
    fid = panda.frame_id(panda.default_ee_frame())
    pin.framesForwardKinematics(panda.model, data, out["q_r"][-1])
    R_d = adm.signals["R_d"].reshape(3, 3)
    np.testing.assert_allclose(pin.log3(data.oMf[fid].rotation @ R_d.T), m / 20.0, atol=1e-6)


def test_joint_references_are_consistent_and_reproduce_x_r(panda):
    """Under a varying force along a circle: q̇_r is the Euler integral of q̈_r (1e-12);
    J(q_r) q̇_r reproduces ẋ_r to 1e-4 m/s (0.1 % of the speed; 2e-5 measured, the
    O(h) Euler forcing of the task-error dynamics) once the CLIK has absorbed the start (ẋ_r(0) = 0
    while the circle starts at 0.13 m/s); the forward difference of x(q_r) agrees with ẋ_r to
    its truncation error, h max|ẍ_r|.
    """
    ref = make_reference("circle", panda, {"radius": 0.04, "frequency": 0.5})
    force = lambda t: np.array([5.0 * np.sin(3 * t), 2.0, -3.0 * np.cos(2 * t)])  # noqa: E731
    adm, out = run_block(panda, ref, force, 0.6, {"Kd": [600.0]})
    np.testing.assert_allclose(out["dq_r"][1:] - out["dq_r"][:-1], H * out["ddq_r"][:-1],
                               atol=1e-12)
    late = np.nonzero(out["t"] > 0.2)[0][:-1]
    jdq = np.array([adm.kinematics(out["q_r"][k], out["dq_r"][k])[2] @ out["dq_r"][k]
                    for k in late[::50]])
    assert np.abs(jdq - out["dx_r"][late[::50]]).max() < 1e-4
    dx_fd = (out["x_q"][late + 1] - out["x_q"][late]) / H
    ddx_max = np.abs(np.diff(out["dx_r"], axis=0)).max() / H
    assert np.abs(dx_fd - out["dx_r"][late]).max() < H * ddx_max
    assert np.abs(out["x_r"] - out["x_d"]).max() > 1e-3  # the force did move x_r


# --- closed loop ---------------------------------------------------------------------------------
def test_closed_loop_push_yields_f_over_kd(panda):
    """Panda, the paper's observer and SMC unchanged: a held 5 N push moves the tool by
    F / K_d = 1 cm (within 2 %: the observer's chatter and tracking error) in 1.5 s.
    """
    cfg = SimulationConfig(robot="panda", duration=1.5, initial_offset=0.0,
                           reference="cartesian_setpoint", admittance_model="task",
                           admittance_params={"Md": [2.0], "Dd": [60.0], "Kd": [500.0]},
                           environment="contact",
                           environment_params={"kind": "force", "force": [0.0, 5.0, 0.0],
                                               "t0": 0.1, "rise": 0.2, "hold": 10.0})
    r = simulate(cfg)
    late = r["t"] > 1.2
    disp = (r["x_tool"] - r["x_d"])[late]
    np.testing.assert_allclose(disp.mean(axis=0), [0.0, 0.01, 0.0], atol=2e-4)
    np.testing.assert_allclose(r["f_hat"][late].mean(axis=0), [0.0, 5.0, 0.0], atol=0.1)


# --- configuration -------------------------------------------------------------------------------
def test_task_references_need_the_task_admittance():
    with pytest.raises(ConfigError, match="add --admittance-model task"):
        SimulationConfig(robot="panda", reference="line")
    with pytest.raises(ConfigError, match="or --admittance-model joint"):
        SimulationConfig(robot="panda", admittance_model="task")
    with pytest.raises(ConfigError, match="unknown admittance model"):
        SimulationConfig(robot="panda", admittance_model="cartesian")
    with pytest.raises(ParameterError, match="Kd"):
        SimulationConfig(robot="panda", reference="line", admittance_model="task",
                         admittance_params={"Kd": [-1.0]})
    with pytest.raises(ParameterError, match="Md"):
        TaskSpaceAdmittance(load_panda(), H, {"Md": [1.0, 2.0]})


def load_panda():
    from arbitrary_time import load_robot

    return load_robot("panda")


def test_waypoints_and_csv_references(panda, tmp_path):
    """Waypoints pass through their points at their times; a CSV of positions is splined."""
    ref = make_reference("waypoints", panda, {"points": [0, 0, 0, 0.1, 0, 0, 0.1, 0.1, 0],
                                              "times": [0.0, 1.0, 2.0]})
    x, dx, _ = ref.task_coordinates(np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(x - ref.origin, [[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0],
                                                [0.1, 0.1, 0]], atol=1e-12)
    np.testing.assert_allclose(dx, 0.0, atol=1e-12)
    with pytest.raises(ParameterError, match="points"):
        make_reference("waypoints", panda, {"points": [0, 0, 0, 1], "times": [0, 1]})
    path = tmp_path / "poses.csv"
    t = np.linspace(0, 1, 11)
    rows = ["t,x,y,z"] + [f"{a},{0.3 + 0.1 * a},{0.0},{0.5}" for a in t]
    path.write_text("\n".join(rows) + "\n")
    ref = make_reference("pose_csv", panda, {"path": str(path)})
    x, dx, ddx = ref.task_coordinates(np.array([0.25, 0.5]))
    np.testing.assert_allclose(x, [[0.325, 0, 0.5], [0.35, 0, 0.5]], atol=1e-12)
    np.testing.assert_allclose(dx, [[0.1, 0, 0]] * 2, atol=1e-12)


@pytest.mark.parametrize("robot", ["panda", "ur5"])
def test_press_scenario_asks_for_a_few_millimetres(robot):
    """The reference goes d = F*(1/K_d + 1/k_e) = 4.3 mm below the surface, no deeper."""
    cfg = scenario_config("press_slide_release", robot)
    ref = make_reference(cfg.reference, load_robot_named(robot), cfg.reference_params)
    x, _, _ = ref.task_coordinates(np.linspace(0, cfg.duration, 901))
    plane_z = cfg.environment_params["point"][2]
    assert plane_z == pytest.approx(ref.origin[2] - CLEARANCE)
    assert plane_z - x[:, 2].min() == pytest.approx(press_depth(), abs=1e-12)
    assert press_depth() < 5e-3 and TARGET_FORCE / SURFACE_STIFFNESS == pytest.approx(1e-3)


def test_press_scenario_observer_is_designed_for_its_windows_or_the_papers():
    """The scenario's observer settles in a quarter of the force claims' switch window and
    steps Eq. (8) implicitly; paper_observer=True leaves every observer value at the paper's.
    """
    from arbitrary_time.observers import OBSERVERS

    designed = scenario_config("press_slide_release", "ur5")
    paper = scenario_config("press_slide_release", "ur5", paper_observer=True)
    assert dict(designed.observer_params) == {"T_o1": 0.005, "T_o2": 0.005,
                                              "implicit_injection": True}
    assert dict(paper.observer_params) == {}
    defaults = OBSERVERS["arbitrary_time"].Params().to_dict()
    assert defaults["T_o2"] == 1.0 and defaults["implicit_injection"] is False
    assert designed.replace(observer_params={}) == paper


def load_robot_named(name):
    from arbitrary_time import load_robot

    return load_robot(name)


# --- command line --------------------------------------------------------------------------------
def test_cli_scenario_list_and_bad_names(tmp_path, capsys):
    """--scenario builds the task for --robot (flags override it); list names the task model,
    its parameters and the scenarios; an unknown scenario is a usage-level input error.
    """
    from arbitrary_time.cli import main
    from arbitrary_time.config import load_config_file
    from arbitrary_time.exceptions import EXIT_BAD_INPUT

    out = tmp_path / "push"
    assert main(["run", "--scenario", "push", "--robot", "ur5", "--duration", "0.02",
                 "--out", str(out), "--quiet"]) == 0
    cfg = load_config_file(out / "config.toml")
    assert cfg.robot == "ur5" and cfg.admittance_model == "task" and cfg.duration == 0.02
    assert cfg.environment_params["kind"] == "force"
    assert main(["list", "--params"]) == 0
    text = capsys.readouterr().out
    for word in ("task ", "Kd_rot", "dls_lambda", "press_slide_release", "cartesian_setpoint"):
        assert word in text, word
    assert main(["run", "--scenario", "bogus", "--robot", "ur5"]) == EXIT_BAD_INPUT
    assert "unknown scenario 'bogus'" in capsys.readouterr().err
