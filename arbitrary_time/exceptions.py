"""Exception hierarchy of arbitrary_time and the CLI exit codes tied to it."""

from __future__ import annotations

from typing import Any

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_BAD_INPUT = 3
EXIT_DIVERGED = 4
EXIT_IO = 5
EXIT_CHECK_FAILED = 6
EXIT_CLAIMS_FAILED = 7  # a judged claim FAILED and --check was given
EXIT_INTERRUPTED = 130
EXIT_HANGUP = 129  # 128 + SIGHUP
EXIT_TERMINATED = 143  # 128 + SIGTERM


class ArbitraryTimeError(Exception):
    """Base class of every error this package raises on purpose.

    Attributes:
        what: one-line description of the problem.
        where: the place it happened (file, link, parameter, step), or "".
        exit_code: the CLI exit code for this kind of error.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, what: str, where: str = "") -> None:
        self.what = what
        self.where = where
        super().__init__(f"{what} ({where})" if where else what)


class ConfigError(ArbitraryTimeError, ValueError):
    """A configuration value, key or combination is invalid."""


class ParameterError(ConfigError):
    """A numeric parameter is outside its valid range.

    Attributes:
        name: the parameter's name.
        value: the rejected value.
        valid: human-readable description of the valid range.
    """

    def __init__(self, name: str, value: Any, valid: str, owner: str = "") -> None:
        self.name = name
        self.value = value
        self.valid = valid
        where = f"{owner}.{name}" if owner else name
        super().__init__(f"{name} = {value!r} is invalid; expected {valid}", where)


class ModelLoadError(ArbitraryTimeError):
    """A robot description could not be found, parsed or accepted."""


class URDFValidationError(ModelLoadError):
    """A URDF parses but describes something non-physical or malformed.

    Attributes:
        path: the URDF file.
        element: the offending link or joint name, or "".
        line: the source line, when known.
    """

    def __init__(self, what: str, path: str, element: str = "", line: int | None = None) -> None:
        self.path = path
        self.element = element
        self.line = line
        parts = [str(path)]
        if element:
            parts.append(element)
        if line is not None:
            parts.append(f"line {line}")
        super().__init__(what, ", ".join(parts))


class URDFDefectWarning(UserWarning):
    """A URDF value that is physically inconsistent but simulable (``strict=True`` refuses it).

    The CLI prints these itself, one clean line each.
    """


class MeshFallbackWarning(UserWarning):
    """A mesh the viewer cannot draw is drawn as a substitute shape (named in the message)."""


class SimulationError(ArbitraryTimeError):
    """A simulation stopped before its end; `result` holds what was computed."""

    exit_code = EXIT_DIVERGED

    def __init__(self, what: str, where: str = "", result: Any = None) -> None:
        super().__init__(what, where)
        self.result = result


class WorkerLost(SimulationError):
    """A worker process of a local pool died (e.g. killed by the OOM killer) while runs were
    in flight; the run it held is lost, so the job stops instead of waiting for it forever.
    """


class SimulationDiverged(SimulationError):
    """A non-finite or huge value appeared in the state, torque or a block's state.

    Attributes:
        variable: the signal's name, index: the element, step: the control step,
        time: the time of that step [s], value: the offending value.
    """

    def __init__(self, variable: str, index: int, step: int, time: float, value: float,
                 result: Any = None) -> None:
        self.variable = variable
        self.index = index
        self.step = step
        self.time = time
        self.value = value
        super().__init__(
            f"simulation diverged: {variable}[{index}] = {value!r}",
            f"step {step}, t = {time:.6g} s",
            result,
        )


class SimulationInterrupted(SimulationError):
    """The run was interrupted (Ctrl-C, or SIGTERM/SIGHUP: exit 143/129); `result` holds the
    steps computed so far.
    """

    exit_code = EXIT_INTERRUPTED

    def __init__(self, what: str, where: str = "", result: Any = None,
                 exit_code: int = EXIT_INTERRUPTED) -> None:
        super().__init__(what, where, result)
        self.exit_code = exit_code


class TerminationSignal(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived (see :mod:`arbitrary_time.termination`); handled like Ctrl-C.

    Attributes:
        signum: the signal number; exit_code: 128 + signum (143 SIGTERM, 129 SIGHUP).
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.exit_code = 128 + signum


class ResultIOError(ArbitraryTimeError):
    """Results could not be written or read because of the file system."""

    exit_code = EXIT_IO


class InputFileError(ArbitraryTimeError):
    """An input file is missing, not a regular file (FIFO, device, folder), too large or
    unreadable; refused before anything is read from it.
    """


class OutputError(ResultIOError):
    """The output path is unsafe to write: not a folder, or a folder holding other files."""


class OutputLocked(OutputError):
    """Another process holds the output folder's lock (a run into it is in progress)."""


class CorruptResultError(ArbitraryTimeError):
    """A saved recording is truncated, altered, of the wrong schema or unsafe to load."""


class CheckFailed(ArbitraryTimeError):
    """`atc-sim check` found a model whose dynamics identities do not hold."""

    exit_code = EXIT_CHECK_FAILED


class ClaimsFailed(ArbitraryTimeError):
    """A judged claim failed and ``--check`` asked for a non-zero exit (paper, study, certify)."""

    exit_code = EXIT_CLAIMS_FAILED
