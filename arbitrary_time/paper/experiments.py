"""The runs behind every figure and claim of the paper reproduction, and their parallel execution.

Each run is a :class:`Job` (a name and a :class:`~arbitrary_time.config.SimulationConfig`).
:func:`run_jobs` schedules the jobs on the executors of ``atc-sim sweep``
(:func:`~arbitrary_time.sweep.executors.make_executor`: a local process pool, or this process
for one worker), each worker process holding a shared step counter for the progress. Each run
is the work function of ``atc-sim sweep`` (:func:`~arbitrary_time.sweep.runs.execute_run`)
and comes back with its recorded arrays as a :class:`RunOutput`; the initial-condition sweep
is a sweep spec (:func:`sweep_spec`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from ..config import SimulationConfig
from ..controllers import CONTROLLERS, ArbitraryTimeSMCParams
from ..exceptions import ConfigError, SimulationError
from ..results import SimulationResult
from ..sweep.executors import heartbeat, make_executor, process_context
from ..sweep.runs import RunTask, execute_run
from ..sweep.spec import SweepSpec, parse_spec

Progress = Callable[[str, float], None]

PAPER_Q0 = (3 * np.pi / 4, np.pi / 4)  # [rad], Section IV of the paper
SWEEP_SEED = 2022
RHO_VALUES = (1 / 7, 1 / 5, 1 / 3, 1 / 2)  # Fig. 4
FAST_T_EC = 0.5  # [s], Fig. 3 (b, d)
MOMENTUM_GAIN = 50.0  # [1/s], classical observer for the comparison figure
SMALL_OFFSET = 0.05  # [rad] panda joint-spring sensitivity run (default offset: the config's)
ROBOT_RUNS: tuple[tuple[str, str, float | None], ...] = (
    ("panda", "joint_spring", None), ("panda", "joint_spring", SMALL_OFFSET),
    ("ur5", "joint_spring", None),
)  # (robot, environment, initial offset [rad] or None for the config default); the contact
# tasks (task-space admittance) are in .contact
SWEEP_KEYS = ("t", "e1", "s_ec", "tau", "tau_ext", "tau_ext_hat", "alpha_o", "r_o")


@dataclasses.dataclass(frozen=True)
class Plan:
    """Horizons and sample counts of one reproduction.

    Attributes:
        quick: the shortened variant (for tests).
        twolink_duration: horizon of the 2-link figure runs [s].
        sweep_samples: number of random initial configurations.
        sweep_duration: horizon of each sweep run [s] (just above T_ec1 + T_ec2).
        robot_duration: horizon of the panda / ur5 runs [s].
        scalar_duration: horizon of the scalar test of Fig. 5 (a, b) [s].
        sweep_seed: seed of the generator that draws the sweep's q(0).
    """

    quick: bool
    twolink_duration: float
    sweep_samples: int
    sweep_duration: float
    robot_duration: float
    scalar_duration: float
    sweep_seed: int = SWEEP_SEED

    @classmethod
    def make(cls, quick: bool) -> "Plan":
        """The full reproduction, or its quick variant (3 s runs, a 5-sample sweep)."""
        if quick:
            return cls(True, twolink_duration=3.0, sweep_samples=5, sweep_duration=3.5,
                       robot_duration=3.0, scalar_duration=1.0)
        return cls(False, twolink_duration=10.0, sweep_samples=50, sweep_duration=3.5,
                   robot_duration=5.0, scalar_duration=2.0)


@dataclasses.dataclass(frozen=True)
class Job:
    """One simulation to run.

    Attributes:
        name: unique key of the run.
        config: its configuration.
        keep: the arrays to send back; () keeps all of them.
    """

    name: str
    config: SimulationConfig
    keep: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class RunOutput:
    """What a worker sends back: the recorded arrays, the metadata and how the run ended."""

    name: str
    arrays: Mapping[str, np.ndarray]
    metadata: Mapping[str, Any]
    status: str
    wall_time_s: float

    def result(self) -> SimulationResult:
        """The run as a :class:`SimulationResult`."""
        return SimulationResult(dict(self.arrays), dict(self.metadata), status=self.status)


def paper_config(duration: float) -> SimulationConfig:
    """The paper's 2-link experiment (Section IV): q(0) = (3π/4, π/4), qe = 0, paper reference."""
    return SimulationConfig(robot="twolink", reference="paper", q0=PAPER_Q0, duration=duration,
                            environment="joint_spring",
                            environment_params={"qe": [0.0, 0.0], "sign": "paper"})


def twolink_jobs(plan: Plan) -> list[Job]:
    """The runs of Figs. 2-5, the momentum-observer comparison and the oracle ablation."""
    base = paper_config(plan.twolink_duration)
    jobs = [Job("base", base),
            Job("fast_tec", base.replace(controller_params={"T_ec1": FAST_T_EC,
                                                            "T_ec2": FAST_T_EC})),
            Job("predefined_time", base.replace(controller="predefined_time")),
            Job("momentum", base.replace(observer="momentum",
                                         observer_params={"gain": MOMENTUM_GAIN})),
            Job("oracle", base.replace(observer_params={"rate_source": "oracle"}))]
    jobs += [Job(rho_job_name(rho), base.replace(controller_params={"rho_ec1": rho,
                                                                    "rho_ec2": rho}))
             for rho in RHO_VALUES if not np.isclose(rho, base_rho(base))]
    return jobs


def base_rho(config: SimulationConfig) -> float:
    """ρ_ec1 of a configuration (the controller's default when not set).

    Raises:
        ConfigError: the configuration's controller is not the arbitrary-time SMC.
    """
    params = CONTROLLERS[config.controller].Params.from_mapping(config.controller_params)
    if not isinstance(params, ArbitraryTimeSMCParams):
        raise ConfigError(f"Fig. 4's ρ_ec runs need the arbitrary_time controller, "
                          f"not {config.controller!r}", "paper.base")
    return float(params.rho_ec1)


def rho_job_name(rho: float) -> str:
    """Name of the Fig. 4 run with ρ_ec1 = ρ_ec2 = rho (e.g. ``rho_1/7``)."""
    return f"rho_1/{round(1 / rho)}"


def sweep_spec(plan: Plan) -> SweepSpec:
    """The initial-condition sweep as a sweep spec (the machinery of ``atc-sim sweep``):
    the paper experiment from q(0) drawn uniformly within the 2-link joint ranges.
    """
    return parse_spec({
        "sweep": {"name": "paper-ic-sweep", "seed": plan.sweep_seed, "keep": list(SWEEP_KEYS)},
        "base": paper_config(plan.sweep_duration).to_dict(),
        "axis": [{"sample": "uniform", "samples": plan.sweep_samples,
                  "ranges": {"q0": "joint_limits"}}]})


def sweep_initial_conditions(plan: Plan) -> np.ndarray:
    """The sweep's q(0), shape (samples, nq) [rad]."""
    return np.array([p.config.q0 for p in sweep_spec(plan).points])


def sweep_jobs(plan: Plan, q0s: np.ndarray) -> list[Job]:
    """The paper experiment from each sweep q(0), keeping only the arrays the sweep measures."""
    base = paper_config(plan.sweep_duration)
    return [Job(sweep_job_name(i), base.replace(q0=tuple(float(x) for x in q0)), SWEEP_KEYS)
            for i, q0 in enumerate(q0s)]


def sweep_job_name(index: int) -> str:
    """Name of the sweep run number ``index``."""
    return f"sweep_{index:03d}"


def robot_jobs(plan: Plan) -> list[Job]:
    """Panda and UR5 with the joint spring (joint-space admittance, sinusoid reference)."""
    jobs = []
    for robot, env, offset in ROBOT_RUNS:
        params = {"sign": "paper"} if env == "joint_spring" else {}
        config = SimulationConfig(robot=robot, reference="sinusoid", environment=env,
                                  environment_params=params, duration=plan.robot_duration)
        if offset is not None:
            config = config.replace(initial_offset=offset)
        jobs.append(Job(robot_job_name(robot, env, offset), config))
    return jobs


def robot_job_name(robot: str, environment: str, offset: float | None = None) -> str:
    """Name of the run of ``robot`` in ``environment`` (with a non-default initial offset)."""
    name = f"{robot}_{environment}"
    return name if offset is None else f"{name}_offset{offset:g}"


def all_jobs(plan: Plan, q0s: np.ndarray) -> list[Job]:
    """Every simulation of the reproduction, the most expensive first (for load balance)."""
    from .contact import contact_jobs

    return contact_jobs(plan) + twolink_jobs(plan) + robot_jobs(plan) + sweep_jobs(plan, q0s)


class _StepCounter:
    """``simulate``'s progress callback adding the steps done to a shared counter; its
    :func:`~arbitrary_time.sweep.executors.heartbeat` lets an in-process run report progress.
    """

    def __init__(self, counter: Any) -> None:
        self.counter, self.last = counter, 0

    def __call__(self, done: int, total: int) -> None:
        if self.counter is not None and done > self.last:
            with self.counter.get_lock():
                self.counter.value += done - self.last
            self.last = done
        heartbeat()


_WORKER_COUNTER: Any = None  # the shared step counter, in a worker process


def _init_worker(counter: Any) -> None:
    """Executor initializer: hand the worker process the shared step counter."""
    global _WORKER_COUNTER
    _WORKER_COUNTER = counter


def job_steps(job: Job) -> int:
    """Control steps of a job (the unit of the reproduction's progress)."""
    return max(1, round(job.config.duration / job.config.control_period))


def run_job(job: Job) -> RunOutput:
    """Run one job (in a worker process) with the sweep's work function, counting its steps
    on the worker's shared counter; a diverged run returns the steps before it.

    Raises:
        SimulationError: the run failed otherwise (its error is named).
    """
    task = RunTask(job.name, 0, {}, job.config.to_dict(), job.keep)
    outcome = execute_run(task, progress=_StepCounter(_WORKER_COUNTER))
    if outcome.arrays is None:
        raise SimulationError(f"run {job.name} failed: {outcome.error}", job.name)
    return RunOutput(job.name, outcome.arrays, outcome.metadata or {},
                     outcome.result_status or "completed", outcome.wall_time_s)


def run_jobs(jobs: Iterable[Job], workers: int | None = 2, progress: Progress | None = None,
             done_weight: float = 1.0) -> dict[str, RunOutput]:
    """Run every job, ``workers`` at a time, and return the outputs by name.

    Args:
        jobs: the runs (names must be unique).
        workers: worker processes (None: every core); 1 runs in this process.
        progress: called as ``progress(label, fraction)`` about every
            :data:`~arbitrary_time.sweep.executors.POLL_INTERVAL` seconds while the jobs run
            and as each one finishes, fraction = simulated steps done / all steps (so an ETA
            can be estimated from the first second on).
        done_weight: the fraction reported once every job is done (the rest is left for
            the caller's later stages).

    Raises:
        ConfigError: fewer than one worker.
        SimulationError: a run failed (the others are stopped).
    """
    jobs = list(jobs)
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError("job names must be unique")
    outputs: dict[str, RunOutput] = {}
    total = sum(job_steps(j) for j in jobs)
    counter = process_context().Value("q", 0)
    label = f"{len(jobs)} runs"

    def report() -> None:
        if progress is not None:
            progress(label, done_weight * min(1.0, counter.value / total))

    with make_executor(workers, initializer=_init_worker, initargs=(counter,)) as executor:
        report()
        for out in executor.imap(run_job, jobs, tick=report):
            outputs[out.name] = out
            label = f"{out.name} done ({len(outputs)}/{len(jobs)} runs)"
            report()
    return outputs
