r"""The closed loop: plant + environment + observer + admittance + controller, stepped at h.

One control step k at :math:`t_k = k h`, as a digital controller runs it:

1. measure :math:`q_k, \dot q_k` (exact, or through the ``[sensor]`` model: encoder, noise,
   differenced velocity, delay) and compute the *model's* M, C, G there;
2. the observer advances over the period that ended, using the torque applied in it;
3. with a contact frame, the wrench estimate :math:`\hat F = (J^T)^+\hat\tau_{ext}` there;
   the admittance model reshapes :math:`q_d(t_k)` (joint space) or :math:`x_d(t_k)` (task
   space, driven by :math:`\hat F`) into :math:`q_r`; the controller returns
   :math:`\tau_k` (saturated if limits are set);
4. every value is checked (non-finite or above 1e10 raises SimulationDiverged), then recorded;
5. the plant (the ``[plant]`` truth, which may differ from the model and has joint friction)
   is integrated over the period with :math:`\tau_{k-d_a}` held (actuation delay
   :math:`d_a`, 0 by default).
"""

from __future__ import annotations

import math
import platform
import signal
import time as _time
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numba import njit

from . import __version__
from .config import SimulationConfig
from .controllers import (
    AdmittanceModel,
    Controller,
    TaskSpaceAdmittance,
    make_admittance,
    make_controller,
)
from .environments import Environment, make_environment
from .exceptions import (
    EXIT_INTERRUPTED,
    ConfigError,
    ModelLoadError,
    ParameterError,
    SimulationDiverged,
    SimulationInterrupted,
)
from .integrators import Plant, substeps
from .joint_ranges import default_start
from .model import PINOCCHIO_SOURCE, URDF_TEXT_SOURCE, RobotModel, load_robot
from .observers import Observer, make_observer
from .plant_model import JointFriction, build_plant, plant_metadata
from .provenance import provenance
from .references import Reference, make_reference
from .results import SimulationResult
from .sensors import ActuationDelay, Sensor, SensorParams
from .signal_info import describe_signals
from .signals import Signals
from .wrench import WrenchEstimator

DIVERGENCE_LIMIT = 1e10
REFERENCE_CHUNK = 4096  # control steps of reference sampled at once
MAX_CONTROL_STEPS = 10**9  # about 8 h of a 7-joint arm at 30 µs per step
MAX_SUBSTEPS = 10_000  # plant steps per control period
MAX_RECORDING_BYTES = 512 * 2**20  # the recording buffers held in memory during a run
ProgressCallback = Callable[[int, int], None]


@njit(cache=True)
def _first_bad(arrays, limit):
    for a in range(len(arrays)):
        x = arrays[a]
        for i in range(x.shape[0]):
            v = x[i]
            if not (abs(v) <= limit):
                return a, i
    return -1, -1


@njit(cache=True)
def _record(sources, columns, records, row) -> None:
    """records[b][row] = sources[b][columns[b]] for every block b (one call per sample)."""
    for b in range(len(sources)):
        src, cols, out = sources[b], columns[b], records[b]
        for i in range(cols.shape[0]):
            out[row, i] = src[cols[i]]


@njit(cache=True)
def _saturate(tau, limit) -> bool:
    hit = False
    for i in range(tau.shape[0]):
        if tau[i] > limit[i]:
            tau[i] = limit[i]
            hit = True
        elif tau[i] < -limit[i]:
            tau[i] = -limit[i]
            hit = True
    return hit


class Simulator:
    """A configured closed loop; :meth:`run` returns a :class:`SimulationResult`."""

    def __init__(self, model: RobotModel, *, observer: Observer, controller: Controller,
                 admittance: AdmittanceModel | TaskSpaceAdmittance, environment: Environment,
                 reference: Reference,
                 duration: float, control_period: float, plant_step: float | None = None,
                 integrator: str = "rk4", record_every: int = 0,
                 q0: np.ndarray | None = None, dq0: np.ndarray | None = None,
                 torque_limit: np.ndarray | None = None, sensor: SensorParams | None = None,
                 seed: int = 0, plant_model: RobotModel | None = None,
                 friction: JointFriction | None = None,
                 metadata: dict[str, Any] | None = None,
                 wrench: WrenchEstimator | None = None,
                 plant_factory: Callable[..., Any] | None = None,
                 compensation: Any = None) -> None:
        self.model = model
        #: the identified friction compensated in the loop (an extension, see
        #: :mod:`arbitrary_time.identification.in_loop`), or None
        self.compensation = compensation
        #: the simulated arm (the truth); the model itself unless ``[plant]`` says otherwise
        self.plant_model = plant_model if plant_model is not None else model
        if self.plant_model.nq != model.nq or self.plant_model.nv != model.nv:
            raise ConfigError("the plant and the model must have the same joints", "plant")
        self.observer, self.controller, self.admittance = observer, controller, admittance
        self.environment, self.reference = environment, reference
        self.wrench = wrench
        self.task_space = bool(getattr(admittance, "task_space", False))
        if self.task_space and (wrench is None or not reference.task_space):
            raise ConfigError("the task-space admittance needs a task reference and a wrench "
                              "estimator", "admittance_model")
        self.h = float(control_period)
        if model.nv == 0:
            raise ConfigError("every joint is locked (nv = 0): there is nothing to control",
                              "config.lock")
        self.n_sub = substeps(self.h, plant_step)
        if self.n_sub > MAX_SUBSTEPS:
            raise ParameterError("plant_step", plant_step,
                                 f"at most {MAX_SUBSTEPS} plant steps per control period "
                                 f"(this gives {self.n_sub:.3g}); raise --plant-step", "config")
        self.n_steps = _control_steps(duration, self.h)
        self.record_every = record_every or max(1, int(round(1e-3 / self.h)))
        self.q0 = np.array(q0 if q0 is not None else reference.sample(np.zeros(1))[0][0],
                           dtype=float)
        self.dq0 = np.array(dq0 if dq0 is not None else np.zeros(model.nv), dtype=float)
        if self.q0.shape != (model.nq,) or self.dq0.shape != (model.nv,):
            raise ConfigError(f"q0 needs {model.nq} values and dq0 {model.nv}; got "
                              f"{self.q0.size} and {self.dq0.size}", "config.q0")
        self.torque_limit = torque_limit
        self.sensor_params = sensor if sensor is not None else SensorParams()
        self.seed = seed
        self.metadata = dict(metadata or {})
        #: the plant integrator: ours (Plant) or another engine's, built by ``plant_factory``
        self.plant: Any = (plant_factory or Plant)(self.plant_model, environment,
                                                   integrator, self.h / self.n_sub, friction)
        if hasattr(self.plant, "describe"):
            self.metadata["plant"] = {**self.metadata.get("plant", {}),
                                      "engine": self.plant.describe()}
        measured = [] if self.sensor_params.is_ideal() else \
            [("q_meas", model.nq, True), ("dq_meas", model.nv, True)]
        self.sim = Signals([("q", model.nq, True), ("dq", model.nv, True),
                            ("tau_ext", model.nv, True), *measured])
        blocks = {"observer": observer.signals, "admittance": admittance.signals,
                  "controller": controller.signals, "environment": environment.signals}
        if wrench is not None:
            blocks["wrench"] = wrench.signals
        engine_signals = getattr(self.plant, "signals", None)  # an engine's contact forces
        if engine_signals is not None:
            blocks["engine"] = engine_signals
        names = set(self.sim.recorded)
        for sig in blocks.values():
            clash = names & set(sig.recorded)
            if clash:
                raise ConfigError(f"two blocks record the same signal(s) {sorted(clash)}",
                                  "simulation")
            names |= set(sig.recorded)
        self._blocks = blocks
        self._recorded = (self.sim, *blocks.values())  # the order of the record buffers
        self._check_recording_size()
        if not self.sensor_params.is_ideal():
            from .sampling_check import check_observer_sensing

            check_observer_sensing(observer, self.sensor_params, model, self.q0, self.h,
                                   self._drive_period)

    @property
    def _drive_period(self) -> float:
        """The sensor's sample period: the plant step with ``drive_rate``, else h."""
        return self.h / self.n_sub if self.sensor_params.drive_rate else self.h

    @property
    def recorded_names(self) -> list[str]:
        """The arrays a run records besides ``t``."""
        return [name for sig in self._recorded for name in sig.recorded]

    @property
    def n_records(self) -> int:
        """Samples the run records: one every ``record_every`` control steps."""
        return (self.n_steps + self.record_every - 1) // self.record_every

    def _check_recording_size(self) -> None:
        """Refuse a run whose recording buffers would exceed :data:`MAX_RECORDING_BYTES`."""
        columns = sum(sig.recorded_columns().size for sig in self._recorded)
        needed = self.n_records * columns * 8
        if needed > MAX_RECORDING_BYTES:
            every = math.ceil(self.record_every * needed / MAX_RECORDING_BYTES)
            raise ConfigError(
                f"recording {self.n_records} samples of {columns} values needs "
                f"{needed / 2**20:.0f} MiB, above the {MAX_RECORDING_BYTES // 2**20} MiB "
                f"limit; record fewer samples with --record-every {every} (or shorten "
                f"--duration)", "config.record_every")

    # ------------------------------------------------------------------------------------
    def run(self, progress: ProgressCallback | None = None,
            faults: Sequence[Any] = ()) -> SimulationResult:
        """Run to the end; raises SimulationDiverged / SimulationInterrupted with ``.result``.

        ``faults`` (tests only): :class:`arbitrary_time.testing.Fault` injections.
        """
        model, obs, ctrl, adm = self.model, self.observer, self.controller, self.admittance
        env, plant, h, n_sub = self.environment, self.plant, self.h, self.n_sub
        sim = self.sim
        q, dq, tau_ext = sim["q"], sim["dq"], sim["tau_ext"]
        tau = ctrl.tau  # the applied torque: the controller's output, saturated in place
        q[:] = self.q0
        dq[:] = self.dq0
        sensed = not self.sensor_params.is_ideal()
        if sensed:
            q_meas, dq_meas = sim["q_meas"], sim["dq_meas"]
            sensor = Sensor(self.sensor_params, model, h, self.seed, q_meas, dq_meas,
                            self._drive_period)
        else:
            q_meas, dq_meas = q, dq
        delayed = ActuationDelay(self.sensor_params.actuation_delay, model.nv) \
            if self.sensor_params.actuation_delay else None
        tau_plant = tau
        drive = sensed and self.sensor_params.drive_rate
        quantum = self.sensor_params.torque_quantum
        tau_held = np.zeros(model.nv)  # the quantized torque the plant receives
        limit = self.torque_limit
        saturation_flag = obs.saturated
        oracle = obs.reads_true_torque
        every = self.record_every
        n_rec = self.n_records
        sources = tuple(sig.data for sig in self._recorded)
        columns = tuple(sig.recorded_columns() for sig in self._recorded)
        records = tuple(np.zeros((n_rec, c.size)) for c in columns)
        # every block's state and outputs (their constants are set once and not scanned)
        check = (sim.checked, obs.signals.checked, adm.signals.checked, ctrl.signals.checked)
        check_names = ("plant", "observer", "admittance", "controller")
        injector: Any = None
        if faults:
            from .testing import FaultInjector

            injector = FaultInjector(self, faults)
        faulty = injector is not None
        saturated = 0
        compute_mcg = model.compute_mcg  # the M, C, G that `atc-sim check` validates
        stride = max(1, self.n_steps // 200)
        tau_ext_hat = obs.tau_ext_hat  # the blocks' buffers, updated in place
        q_r, dq_r, ddq_r = adm.q_r, adm.dq_r, adm.ddq_r
        obs_step, ctrl_step = obs.step, ctrl.step
        env_torque = getattr(plant, "external_torque", env.torque)  # an engine's own contact
        task = self.task_space
        adm_step: Any = getattr(adm, "step_task" if task else "step")
        wrench_step = self.wrench.step if self.wrench is not None else None
        f_hat = self.wrench.f_hat if self.wrench is not None else None
        plant_single, dt = plant.single_step, plant.dt
        env_each_step = not plant.provides_tau_ext
        oracle_tau_ext = tau_ext if oracle else None  # only the oracle ablation reads it
        comp = self.compensation
        tau_obs = tau if comp is None else comp.model_torque  # the observer's input torque
        rec = 0
        k = 0
        wall = _time.perf_counter()
        try:
            if sensed:
                sensor.measure(0, q, dq)
            self._reset(q_meas, dq_meas)
            for k in range(self.n_steps):
                t = k * h
                if faulty:
                    injector.before_environment(k)
                if sensed and k:
                    sensor.measure(k, q, dq)
                M, C, G = compute_mcg(q_meas, dq_meas)
                if env_each_step or not k:
                    env_torque(t, q, dq, tau_ext)
                if faulty:
                    injector.after_environment(k)
                if k:
                    obs_step(q_meas, dq_meas, tau_obs, M, C, G, oracle_tau_ext)
                j = k % REFERENCE_CHUNK
                if j == 0:  # sample the reference a chunk at a time (bounded memory)
                    chunk = np.arange(k, min(k + REFERENCE_CHUNK, self.n_steps)) * h
                    q_d, dq_d, ddq_d = self.reference.sample(chunk)
                    if task:
                        x_d, dx_d, ddx_d = self.reference.task_coordinates(  # type: ignore
                            chunk)
                if wrench_step is not None:
                    wrench_step(q_meas, tau_ext_hat)
                if task:
                    adm_step(q_d[j], x_d[j], dx_d[j], ddx_d[j], f_hat)
                else:
                    adm_step(q_d[j], dq_d[j], ddq_d[j], tau_ext_hat)
                ctrl_step(q_meas, dq_meas, q_r, dq_r, ddq_r, tau_ext_hat, M, C, G)
                if comp is not None:
                    comp.compensate(tau, dq_meas, dq_r)
                if limit is not None:
                    hit = _saturate(tau, limit)
                    saturated += hit
                    saturation_flag[0] = 1.0 if hit else 0.0
                if comp is not None:
                    comp.observed(tau)
                which, idx = _first_bad(check, DIVERGENCE_LIMIT)
                if which >= 0:
                    raise self._diverged(which, idx, check, check_names, k, t)
                if k % every == 0:
                    _record(sources, columns, records, rec)
                    rec += 1
                if delayed is not None:
                    tau_plant = delayed.push(tau)
                if quantum:  # the drive's torque resolution (of the command it received)
                    np.multiply(np.round((tau if delayed is None else tau_plant) / quantum),
                                quantum, out=tau_held)
                    tau_plant = tau_held
                if drive:  # the drive samples its encoder at every plant step
                    for i in range(n_sub):
                        plant_single(t + i * dt, q, dq, tau_plant, dt, (k + 1) * h, tau_ext)
                        sensor.sample(q, dq)
                elif n_sub == 1:
                    plant_single(t, q, dq, tau_plant, dt, (k + 1) * h, tau_ext)
                else:
                    plant.step(t, q, dq, tau_plant, n_sub, (k + 1) * h, tau_ext)
                if progress is not None and k % stride == 0:
                    progress(k, self.n_steps)
        except SimulationDiverged as exc:
            exc.result = self._result(records, rec, "diverged", saturated, wall, k)
            raise
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM/SIGHUP (TerminationSignal)
            signum = getattr(exc, "signum", None)
            status = "interrupted" if signum is None else "terminated"
            result = self._result(records, rec, status, saturated, wall, k)
            what = "interrupted" if signum is None else \
                f"terminated by {signal.Signals(signum).name}"
            raise SimulationInterrupted(what, f"step {k}, t = {k * h:.6g} s", result,
                                        getattr(exc, "exit_code", EXIT_INTERRUPTED)) from None
        if progress is not None:
            progress(self.n_steps, self.n_steps)
        return self._result(records, rec, "completed", saturated, wall, self.n_steps)

    # ------------------------------------------------------------------------------------
    def _reset(self, q: np.ndarray, dq: np.ndarray) -> None:
        self.observer.reset(q, dq, self.model.terms(q, dq))
        self.admittance.reset()
        self.controller.reset()
        if self.wrench is not None:
            self.wrench.reset()
        self.environment.signals.clear()
        if hasattr(self.plant, "reset"):  # an engine's own state (MuJoCo's data)
            self.plant.reset()

    def _diverged(self, which, idx, check, names, k, t) -> SimulationDiverged:
        value = float(check[which][idx])
        if which == 0:
            var, i = self.sim.locate(idx)
        else:
            sig = self._blocks[names[which]]
            name, i = sig.locate(idx)
            var = f"{names[which]}.{name}"
        return SimulationDiverged(var, i, k, float(t), value)

    def _result(self, records, n, status, saturated, wall, completed) -> SimulationResult:
        """The result of the ``n`` recorded samples; ``completed`` control steps were run."""
        every = self.record_every
        idx = np.arange(n) * every
        t = idx * self.h
        if n:
            q_d, dq_d, _ = self.reference.sample(t)
        else:  # diverged at step 0: a valid recording with no samples
            q_d, dq_d = np.zeros((0, self.model.nq)), np.zeros((0, self.model.nv))
        arrays: dict[str, np.ndarray] = {"t": t, "q_d": q_d, "dq_d": dq_d}
        for sig, buf in zip(self._recorded, records):
            arrays.update(sig.split(buf[:n]))
        meta = dict(self.metadata)
        meta.update({
            "steps": int(self.n_steps),
            "steps_completed": int(completed),
            "record_every": int(every),
            "control_period": self.h,
            "plant_substeps": int(self.n_sub),
            "saturated_steps": int(saturated),
            "wall_time_s": round(_time.perf_counter() - wall, 3),
            "observer": {"name": self.observer.name, "params": self.observer.params.to_dict(),
                         "oracle": bool(self.observer.reads_true_torque)},
            "controller": {"name": self.controller.name,
                           "params": self.controller.params.to_dict()},
            "signals": describe_signals(self.model, arrays),
            "admittance": {"name": self.admittance.name, "enabled": bool(self.admittance.enabled),
                           "params": self.admittance.params.to_dict()},
        })
        return SimulationResult(arrays, meta, status=status)


# ----------------------------------------------------------------------------------------
def build_simulator(config: SimulationConfig, model: RobotModel | None = None, *,
                    environment: Callable[..., Any] | None = None,
                    reference: Callable[..., Any] | None = None) -> Simulator:
    """Construct every block of a run from its configuration.

    Args:
        config: the run's configuration.
        model: an already loaded robot (must be the one ``config.robot`` names).
        environment: a function ``fn(t, q, dq) -> tau_ext`` used instead of
            ``config.environment`` (see :mod:`arbitrary_time.user_functions`).
        reference: a function ``fn(t) -> (q_d, dq_d, ddq_d)`` used instead of
            ``config.reference``.
    """
    from .user_functions import FunctionReference, FunctionTorque, import_path, reimportable

    user: dict[str, Any] = {}
    for kind, fn in (("environment", environment), ("reference", reference)):
        if fn is not None:
            config = config.replace(**{kind: "function",
                                       f"{kind}_params": {"function": import_path(fn)}})
            user[kind] = {"function": import_path(fn), "reimportable": reimportable(fn)}
    if model is None:
        model = robot_from_config(config)
    else:
        _check_model_matches(config, model)
    plant_params = config.plant_params
    plant_model, friction = build_plant(model, plant_params, lock=config.lock,
                                        gravity=config.gravity)
    plant_factory = None
    if plant_params.engine == "mujoco":
        from .mujoco_plant import make_mujoco_plant

        plant_factory = make_mujoco_plant(plant_params)
    robot, compensation = model, None
    if config.identified:  # the identified model for the observer and the controller
        from .identification.in_loop import FrictionCompensation, load_identified

        model, identified_friction = load_identified(config.identified, robot)
        compensation = FrictionCompensation(identified_friction)
    h = config.control_period
    observer = make_observer(config.observer, model, h, config.observer_params)
    controller = make_controller(config.controller, model, h, config.controller_params)
    env_block = FunctionTorque(plant_model, fn=environment) if environment is not None else \
        make_environment(config.environment, plant_model, config.environment_params)
    ref_block = FunctionReference(model, fn=reference) if reference is not None else \
        make_reference(config.reference, model, config.reference_params)
    admittance = make_admittance(config.admittance_model, model, h, config.admittance_params,
                                 enabled=config.admittance,
                                 frame=getattr(ref_block, "frame", ""))
    wrench = None
    if isinstance(admittance, TaskSpaceAdmittance):
        wrench = WrenchEstimator(model, admittance.frame, admittance.rows)
    elif getattr(env_block, "frame", None):
        wrench = WrenchEstimator(model, getattr(env_block, "frame"))
    q0 = np.array(config.q0) if config.q0 else None
    if q0 is None:
        q_start = ref_block.sample(np.zeros(1))[0][0]
        q0 = default_start(model, q_start, config.initial_offset)
    dq0 = np.array(config.dq0) if config.dq0 else None
    limit = _torque_limit(config, model)
    origin = provenance()
    metadata = {"config": config.to_dict(), "robot": robot_metadata(robot),
                "plant": plant_metadata(plant_model, plant_params, friction),
                "sensor": config.sensor_params.to_dict(),
                "versions": versions(), "git_revision": origin["git_revision"],
                "provenance": origin, "seed": config.seed}
    if user:
        metadata["user_functions"] = user
    if compensation is not None:
        metadata["identified"] = compensation.metadata(config.identified, model)
    return Simulator(model, observer=observer, controller=controller, admittance=admittance,
                     environment=env_block, reference=ref_block, duration=config.duration,
                     control_period=h, plant_step=config.plant_step,
                     integrator=config.integrator, record_every=config.record_every, q0=q0,
                     dq0=dq0, torque_limit=limit, sensor=config.sensor_params,
                     seed=config.seed, plant_model=plant_model, friction=friction,
                     metadata=metadata, wrench=wrench, plant_factory=plant_factory,
                     compensation=compensation)


def simulate(config: SimulationConfig | None = None, *, model: RobotModel | None = None,
             progress: ProgressCallback | None = None, faults: Sequence[Any] = (),
             **overrides: Any) -> SimulationResult:
    """Run one configuration and return its result.

    Args:
        config: the run's configuration; keyword ``overrides`` are applied on top (same names,
            e.g. ``simulate(robot="panda", duration=2.0)``).
        model: an already loaded robot (must match ``config.robot``), to skip reloading.
        progress: called as ``progress(step, n_steps)`` about 200 times per run.
        faults: fault injections for tests (:class:`arbitrary_time.testing.Fault`).
        **overrides: configuration fields replacing those of ``config``; ``environment`` may
            also be a function ``fn(t, q, dq) -> tau_ext`` and ``reference`` a function
            ``fn(t) -> (q_d, dq_d, ddq_d)`` (see :mod:`arbitrary_time.user_functions`).

    Raises:
        SimulationDiverged, SimulationInterrupted: with the steps before it in ``.result``.
    """
    from .user_functions import is_user_function

    functions = {kind: overrides.pop(kind) for kind in ("environment", "reference")
                 if is_user_function(overrides.get(kind))}
    config = (config or SimulationConfig()).replace(**overrides) if overrides else \
        (config or SimulationConfig())
    return build_simulator(config, model, **functions).run(progress=progress, faults=faults)


def _check_model_matches(config: SimulationConfig, model: RobotModel) -> None:
    """A model passed with a config must be the robot the config names (else it is saved
    under the wrong name).
    """
    if config.robot == model.source:
        return
    path = Path(config.robot).expanduser()
    if path.suffix.lower() == ".urdf" and model.urdf_path is not None \
            and path.resolve() == Path(model.urdf_path).resolve():
        return
    raise ConfigError(f"the configuration names robot {config.robot!r} but the model passed is "
                      f"{model.name!r} (source {model.source!r}); set robot = {model.source!r} "
                      f"or leave the model out", "config.robot")


def robot_from_config(config: SimulationConfig) -> RobotModel:
    """The robot a configuration names, loaded with its lock, gravity and URDF options."""
    return load_robot(config.robot, lock=config.lock, gravity=config.gravity,
                      strict=config.strict, repair_inertia=config.repair_inertia,
                      package_dirs=config.package_dirs)


def robot_from_metadata(metadata: dict[str, Any]) -> RobotModel:
    """The robot of a saved run, rebuilt as it was simulated (lock, gravity, strict, repairs).

    Raises:
        ModelLoadError: the run's robot was a ``pinocchio.Model`` (nothing to reload), or it
            cannot be loaded.
    """
    robot, cfg = metadata.get("robot", {}), metadata.get("config", {})
    source = robot.get("source", cfg.get("robot", ""))
    if source == PINOCCHIO_SOURCE:
        raise ModelLoadError("this run's robot was a pinocchio.Model given through the API; "
                             "replay it from Python (arbitrary_time.visualization.write_html)",
                             "metadata.json")
    if source == URDF_TEXT_SOURCE:
        source = robot.get("urdf_text") or ""
    load = robot.get("load")
    if not isinstance(load, dict):  # recorded before the load options were
        load = {"lock": cfg.get("lock"), "gravity": cfg.get("gravity")}
    return load_robot(source, lock=load.get("lock"), gravity=load.get("gravity"),
                      strict=bool(load.get("strict", False)),
                      repair_inertia=bool(load.get("repair_inertia", False)),
                      package_dirs=load.get("package_dirs") or ())


def _control_steps(duration: float, h: float) -> int:
    """round(duration / h), refused unless it is at least 2 and at most MAX_CONTROL_STEPS."""
    ratio = duration / h
    if not math.isfinite(ratio) or ratio > MAX_CONTROL_STEPS:
        raise ParameterError("duration", duration,
                             f"at most {MAX_CONTROL_STEPS:.0e} control periods of {h:g} s "
                             f"(this needs {ratio:.3g}); shorten --duration or raise "
                             f"--control-period", "config")
    n = int(round(ratio))
    if n < 2:
        raise ParameterError("duration", duration,
                             f"at least two control periods (2 x {h:g} s); lengthen "
                             f"--duration or shorten --control-period", "config")
    return n


def _torque_limit(config: SimulationConfig, model: RobotModel) -> np.ndarray | None:
    tl = config.torque_limit
    if tl == "none":
        return None
    if tl == "urdf":
        lim = model.effort_limit
        if np.any(lim <= 0) or not np.all(np.isfinite(lim)):
            raise ConfigError("the URDF does not give a positive effort limit for every joint",
                              "config.torque_limit")
        return lim
    vals = np.array(tl, dtype=float)
    if vals.size == 1:
        return np.full(model.nv, vals[0])
    if vals.size != model.nv:
        raise ParameterError("torque_limit", list(tl), f"1 or {model.nv} values", "config")
    return vals


def robot_metadata(model: RobotModel) -> dict[str, Any]:
    """Where the robot came from, a checksum of its URDF, its defects and repairs, and the
    options it was loaded with (``load``), so that a replay rebuilds the simulated model.
    """
    meta: dict[str, Any] = {
        "name": model.name, "source": model.source,
        "urdf": str(model.urdf_path) if model.urdf_path is not None else None,
        "urdf_sha256": model.checksum, "dynamics_sha256": model.dynamics_checksum(),
        "total_mass": model.total_mass, "nq": model.nq, "nv": model.nv,
        "joint_names": list(model.joint_names), "joint_types": list(model.joint_types),
        "locked_joints": list(model.locked_joints), "gravity": model.gravity,
        "mimic_joints": [{"joint": m.joint, "leader": m.leader, "multiplier": m.multiplier,
                          "offset": m.offset} for m in model.mimic_joints],
        "defects": [d.to_dict() for d in model.defects],
        "repairs": [r.to_dict() for r in model.repairs],
        "load": {**model.load_options, "lock": list(model.locked_joints),
                 "gravity": model.gravity},
    }
    if model.urdf_path is None and model.urdf_text is not None:
        meta["urdf_text"] = model.urdf_text  # a URDF given as text: kept for the replay
    return meta


def versions() -> dict[str, str]:
    """Versions of the packages that shape a result."""
    import numba
    import pinocchio

    return {"arbitrary_time": __version__, "pinocchio": pinocchio.__version__,
            "numpy": np.__version__, "numba": numba.__version__,
            "python": platform.python_version()}
