r"""Your own external torque and reference as plain Python functions.

Two registered blocks wrap a function, validated like every other block: shape and
finiteness are checked on a probe call when the block is built, the shape on every call
after (a non-finite torque during a run stops it as diverged, keeping the steps before it):

``environment = "function"``
    ``fn(t, q, dq) -> tau_ext``: t [s], q (nq,), q̇ (nv,) [rad/s] give the true external joint
    torque (nv,) [N m] acting on the plant (the observer never sees it).
``reference = "function"``
    ``fn(t) -> (q_d, dq_d, ddq_d)``: t [s] gives the desired joint coordinates θ_d (nv,)
    [rad or m] and their first two derivatives (mapped to q_d like every reference).

From Python, pass the function itself: ``simulate(config, environment=fn, reference=fn)``
(or build the blocks with :func:`torque_function` / :func:`reference_function`). In a TOML
file or on the command line, name it by import path: ``environment = "function"`` with
``environment_params.function = "my_module:my_force"`` (``--env-param
function=my_module:my_force``). A function passed directly is recorded by the same import
path; a lambda or a local function cannot be re-imported, so such a run's ``config.toml``
does not reproduce it (its metadata says so).

A configuration naming a function is code: importing the module runs it. So an import path
is only followed when the user has said so for this process: ``--allow-functions`` on the
command line, or :func:`allow_imports` (a context manager, or call it once) in Python. A file
alone (a TOML, a saved ``config.toml``, a sweep spec) never imports anything (the example
functions of this module, :data:`SHIPPED_FUNCTIONS`, excepted). ``python -m
arbitrary_time`` does not search the working folder (the module form puts it first on
``sys.path``): put your module on ``PYTHONPATH`` (e.g. ``PYTHONPATH=.``) to name it.

Any failure of the import or of the probe call (an exception, ``SystemExit``, a function that
reads the terminal) is a :class:`~arbitrary_time.exceptions.ConfigError` naming the function.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import sys
from typing import Any, Callable, Iterator

import numpy as np

from .environments import ENVIRONMENTS, Environment
from .exceptions import ConfigError
from .model import RobotModel
from .parameters import Params, param
from .references import REFERENCES, Reference

TorqueFunction = Callable[[float, np.ndarray, np.ndarray], Any]
ReferenceFunction = Callable[[float], tuple[Any, Any, Any]]
ALLOW_FLAG = "--allow-functions"
_ALLOWED = [False]  # whether import paths may be followed in this process


@contextlib.contextmanager
def _allowing(previous: bool) -> Iterator[None]:
    try:
        yield
    finally:
        _ALLOWED[0] = previous


def allow_imports(allowed: bool = True) -> contextlib.AbstractContextManager[None]:
    """Let configurations of this process import the functions they name (or forbid it).

    Takes effect at once; used as ``with allow_imports(): ...`` the previous setting comes
    back when the block ends. The command line calls it for ``--allow-functions``.
    """
    previous, _ALLOWED[0] = _ALLOWED[0], bool(allowed)
    return _allowing(previous)


def imports_allowed() -> bool:
    """Whether import paths of user functions may be followed in this process."""
    return _ALLOWED[0]


def import_path(fn: Callable[..., Any]) -> str:
    """``module:qualname`` of a function, the form ``load_function`` reads back."""
    return f"{getattr(fn, '__module__', '?')}:{getattr(fn, '__qualname__', repr(fn))}"


def reimportable(fn: Callable[..., Any]) -> bool:
    """Whether ``load_function(import_path(fn))`` would give ``fn`` back (looked up in the
    modules already imported; nothing is imported).
    """
    module_name, _, attr = import_path(fn).partition(":")
    obj: Any = sys.modules.get(module_name)
    try:
        for part in attr.split("."):
            obj = getattr(obj, part)
    except AttributeError:
        return False
    return obj is fn


def load_function(path: str, owner: str) -> Callable[..., Any]:
    """The function named ``module:name`` (``name`` may be dotted, e.g. ``Class.method``).

    Raises:
        ConfigError: imports are not allowed (:func:`allow_imports`), malformed path, the
            import fails in any way (an exception or ``SystemExit``), the name is missing or
            not callable.
    """
    module_name, sep, attr = path.partition(":")
    if not sep or not module_name or not attr:
        raise ConfigError(f"function {path!r} must be written 'module:name'", owner)
    if not imports_allowed() and path not in SHIPPED_FUNCTIONS:
        raise ConfigError(f"function {path!r} would import and run code named by a "
                          f"configuration; allow it with {ALLOW_FLAG} (or, in Python, "
                          f"arbitrary_time.user_functions.allow_imports(), or pass the "
                          f"function itself)", owner)
    try:
        with _no_terminal():
            obj: Any = importlib.import_module(module_name)
        for part in attr.split("."):
            obj = getattr(obj, part)
    except (Exception, SystemExit) as exc:
        raise ConfigError(f"cannot import {path!r}: {_failure(exc)}", owner) from None
    if not callable(obj):
        raise ConfigError(f"{path!r} is not callable", owner)
    return obj


def _failure(exc: BaseException) -> str:
    """One line naming an exception raised by user code."""
    if isinstance(exc, SystemExit):
        return f"it exited (SystemExit {exc.code!r})"
    return f"{type(exc).__name__}: {exc}"[:300]


@contextlib.contextmanager
def _no_terminal() -> Iterator[None]:
    """User code runs with an empty standard input, so reading it ends at once (EOFError)
    instead of waiting for a terminal.
    """
    saved = sys.stdin
    sys.stdin = io.StringIO()
    try:
        yield
    finally:
        sys.stdin = saved


def probe(fn: Callable[..., Any], args: tuple, where: str) -> Any:
    """``fn(*args)``, the probe call of a block; any failure (an exception, ``SystemExit``,
    reading standard input) is a ConfigError naming the function.
    """
    try:
        with _no_terminal():
            return fn(*args)
    except ConfigError:
        raise
    except (Exception, SystemExit) as exc:
        raise ConfigError(f"the function failed on its probe call: {_failure(exc)}", where) \
            from None


SHIPPED_FUNCTIONS = frozenset({"arbitrary_time.user_functions:viscous_medium"})
"""The example functions of this module, named without ``--allow-functions`` (the toolkit's
own code, imported already)."""


def _with_function(params: Any, fn: Callable[..., Any]) -> dict[str, Any]:
    """The parameters with ``function`` set to fn's import path (other keys kept, checked)."""
    values = params.to_dict() if isinstance(params, Params) else dict(params or {})
    return {**values, "function": import_path(fn)}


def _resolve(block: Any, fn: Callable[..., Any] | None,
             section: str) -> tuple[Callable[..., Any], str]:
    """The block's function (``fn``, or the one its ``function`` parameter names) and how
    messages name it.

    Raises:
        ConfigError: neither is given, or the import path does not resolve.
    """
    owner, path = block.Params.owner, block.params.function
    if fn is None:
        if not path:
            raise ConfigError(f"{section} 'function' needs {section}_params.function = "
                              "'module:name' (or pass the function from Python)", owner)
        fn = load_function(path, owner)
    return fn, f"{owner} {path}"


def _vector(value: Any, n: int, what: str, owner: str, t: float,
            finite: bool = True) -> np.ndarray:
    """``value`` as a float vector of n entries (finite if ``finite``), or a ConfigError."""
    try:
        x = np.asarray(value, dtype=float)
    except Exception:  # user code's objects may raise anything here
        raise ConfigError(f"{what} at t = {t:g} s is {value!r}, not {n} numbers", owner) \
            from None
    if x.shape != (n,):
        raise ConfigError(f"{what} at t = {t:g} s has shape {x.shape}; expected ({n},)", owner)
    if finite and not np.all(np.isfinite(x)):
        raise ConfigError(f"{what} at t = {t:g} s is not finite: {x.tolist()}", owner)
    return x


class FunctionTorqueParams(Params):
    """A user function giving the external torque."""

    owner = "environment.function"
    function: str = param("", doc="import path 'module:name' of fn(t, q, dq) -> tau_ext [N m]")


VISCOUS_DAMPING = 0.5  # [N m s/rad] of viscous_medium


def viscous_medium(t: float, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
    """An example torque function for any arm: a viscous medium, τ_ext = −c q̇ (c = 0.5 N m s).

    Usable as ``environment_params.function = "arbitrary_time.user_functions:viscous_medium"``.
    """
    return -VISCOUS_DAMPING * np.asarray(dq)


class FunctionTorque(Environment):
    r""":math:`\tau_{ext} = f(t, q, \dot q)`, a user function (checked: nv values, finite at
    the probe call; a non-finite value during a run stops it as diverged).
    """

    name = "function"
    description = "your function fn(t, q, dq) -> tau_ext (environment_params.function)"
    Params = FunctionTorqueParams
    contract_params = {"function": "arbitrary_time.user_functions:viscous_medium"}

    def __init__(self, model: RobotModel, params: Any = None,
                 fn: TorqueFunction | None = None) -> None:
        if fn is not None:
            params = _with_function(params, fn)
        super().__init__(model, params)
        self.fn, self._where = _resolve(self, fn, "environment")
        zero = np.zeros(model.nv)
        value = probe(self.fn, (0.0, model.home(), zero.copy()), self._where)
        _vector(value, self.nv, "tau_ext", self._where, 0.0)

    def torque(self, t, q, dq, out) -> None:
        """Call the function (on copies of q, q̇); a non-finite value is left to the
        simulator's divergence check, which stops the run and keeps the steps before it.
        """
        value = self.fn(t, q.copy(), dq.copy())
        out[:] = _vector(value, self.nv, "tau_ext", self._where, t, finite=False)


class FunctionReferenceParams(Params):
    """A user function giving the desired trajectory."""

    owner = "reference.function"
    function: str = param("", doc="import path 'module:name' of fn(t) -> (q_d, dq_d, ddq_d)")


class FunctionReference(Reference):
    """θ_d(t), θ̇_d(t), θ̈_d(t) from a user function, sampled one time at a time."""

    name = "function"
    description = "your function fn(t) -> (q_d, dq_d, ddq_d) (reference_params.function)"
    Params = FunctionReferenceParams

    def __init__(self, model: RobotModel, params: Any = None,
                 fn: ReferenceFunction | None = None) -> None:
        if fn is not None:
            params = _with_function(params, fn)
        super().__init__(model, params)
        self.fn, self._where = _resolve(self, fn, "reference")
        probe(self.joint_coordinates, (np.zeros(1),), self._where)  # fail early

    def joint_coordinates(self, t):
        n = self.nv
        out = np.empty((3, len(t), n))
        for k, tk in enumerate(np.asarray(t, dtype=float)):
            value = self.fn(float(tk))
            if not isinstance(value, (tuple, list)) or len(value) != 3:
                raise ConfigError(f"the reference function must return (q_d, dq_d, ddq_d); at "
                                  f"t = {tk:g} s it returned {value!r:.80}", self._where)
            for i, (part, name) in enumerate(zip(value, ("q_d", "dq_d", "ddq_d"))):
                out[i, k] = _vector(part, n, name, self._where, float(tk))
        return out[0], out[1], out[2]


def torque_function(model: RobotModel, fn: TorqueFunction) -> FunctionTorque:
    """An environment block from ``fn(t, q, dq) -> tau_ext`` (validated on a probe call)."""
    return FunctionTorque(model, fn=fn)


def reference_function(model: RobotModel, fn: ReferenceFunction) -> FunctionReference:
    """A reference block from ``fn(t) -> (q_d, dq_d, ddq_d)`` (validated on a probe call)."""
    return FunctionReference(model, fn=fn)


def is_user_function(value: Any) -> bool:
    """Whether a config value is a function to wrap (not a registered name)."""
    return callable(value) and not isinstance(value, (str, type))


ENVIRONMENTS.setdefault(FunctionTorque.name, FunctionTorque)
REFERENCES.setdefault(FunctionReference.name, FunctionReference)
