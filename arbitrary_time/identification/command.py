"""``atc-sim excite`` and ``atc-sim identify``: their parsers and what they run."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any, Callable

from ..exceptions import EXIT_OK, ConfigError


def add_excite_parser(sub: Any, formatter: type[argparse.HelpFormatter],
                      add_robot_args: Callable[..., None]) -> None:
    """Register ``atc-sim excite``."""
    excite = sub.add_parser(
        "excite", formatter_class=formatter, help="an exciting trajectory for identification",
        description="Optimize a Fourier-series trajectory (rest to rest, within the URDF's "
                    "limits) for the condition number of the base regressor; write "
                    "DIR/config.toml and DIR/excitation.csv for 'atc-sim run --config'.")
    add_robot_args(excite, required=True)
    excite.add_argument("--duration", type=float, default=30.0,
                        help="length of the run [s], a whole number of periods")
    excite.add_argument("--period", type=float, default=10.0,
                        help="period of the Fourier series [s] (repeated over --duration)")
    excite.add_argument("--harmonics", type=int, default=5, help="harmonics per joint")
    excite.add_argument("--seed", type=int, default=0, help="seed of the optimizer's start")
    excite.add_argument("--iterations", type=int, default=40,
                        help="optimizer iterations (L-BFGS-B)")
    excite.add_argument("--out", required=True, metavar="DIR", help="output folder")
    excite.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def add_identify_parser(sub: Any, formatter: type[argparse.HelpFormatter],
                        add_robot_args: Callable[..., None]) -> None:
    """Register ``atc-sim identify``."""
    ident = sub.add_parser(
        "identify", formatter_class=formatter, help="identify base parameters and friction",
        description="Identify the arm's base inertial parameters and joint friction from a "
                    "run folder or a CSV log (columns t, q.<joint>, [dq.<joint>], "
                    "tau.<joint>; see docs/identification.md) and write DIR/model.urdf, "
                    "friction.toml, identification.json and torque.png.")
    ident.add_argument("recording", metavar="RECORDING", help="run folder or CSV file")
    add_robot_args(ident)
    ident.add_argument("--out", required=True, metavar="DIR", help="output folder")
    ident.add_argument("--validate", metavar="RECORDING",
                       help="a second recording (another trajectory) to predict")
    ident.add_argument("--cutoff", type=float, default=10.0,
                       help="cut-off of the zero-phase Butterworth low-pass [Hz]")
    ident.add_argument("--filter-order", type=int, default=4, help="order of the low-pass")
    ident.add_argument("--coulomb-velocity", type=float, default=1e-3,
                       help="v_s of the Coulomb term f_c tanh(v / v_s) [rad/s]")
    ident.add_argument("--offset", action="store_true",
                       help="also identify a constant torque offset per joint")
    ident.add_argument("--decimate", type=int, default=0,
                       help="keep one sample in N after filtering (0 = about 10 per "
                            "1/cutoff)")
    ident.add_argument("--max-condition", type=float, default=1e4,
                       help="refuse a recording whose base regressor is worse conditioned")
    ident.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def _model(args: argparse.Namespace) -> Any:
    from ..model import load_robot

    source = args.robot or (os.path.abspath(args.urdf) if args.urdf else None)
    if source is None:
        return None
    return load_robot(source, lock=getattr(args, "lock", None),
                      strict=getattr(args, "strict", False),
                      repair_inertia=getattr(args, "repair_inertia", False),
                      package_dirs=[str(Path(p).expanduser().resolve())
                                    for p in getattr(args, "package_dirs", ()) or ()])


INSTALL_HINT = 'pip install "arbitrary-time[identify]"'


def require_scipy(command: str) -> None:
    """Refuse ``command`` with the install line when SciPy (the ``identify`` extra) is absent."""
    import importlib.util

    if importlib.util.find_spec("scipy") is None:
        raise ConfigError(f"atc-sim {command} needs SciPy (filters, QR, the optimizer); "
                          f"install it with: {INSTALL_HINT}", command)


def cmd_excite(args: argparse.Namespace) -> int:
    """Design the trajectory, print its condition number, write the folder."""
    require_scipy("excite")
    from ..config import SimulationConfig
    from .excitation import design
    from .excite_output import excitation_config, write_excitation

    for name in ("duration", "period"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"--{name} must be a positive number of seconds", f"--{name}")
    periods = args.duration / args.period
    if abs(periods - round(periods)) > 1e-9 or round(periods) < 1:
        raise ConfigError(f"--duration ({args.duration:g} s) must be a whole number of "
                          f"periods ({args.period:g} s)", "--duration")
    model = _model(args)
    traj, cond = design(model, period=args.period, harmonics=args.harmonics, seed=args.seed,
                        iterations=args.iterations)
    robot = args.robot or os.path.abspath(args.urdf)
    base = SimulationConfig(robot=robot, lock=getattr(args, "lock", None),
                            package_dirs=tuple(getattr(args, "package_dirs", ()) or ()))
    config = excitation_config(base, args.duration)
    out = write_excitation(args.out, config, traj, model.joint_names)
    print(f"condition number of the base regressor [W_b | F] along the trajectory: {cond:.4g}")
    print(f"wrote {out}/config.toml and {out}/excitation.csv; run it with "
          f"'atc-sim run --config {out}/config.toml' (add your [plant] / [sensor])")
    return EXIT_OK


def cmd_identify(args: argparse.Namespace) -> int:
    """Identify, print the regrouping and parameters, write the folder."""
    require_scipy("identify")
    from ..simulation import robot_from_metadata
    from .filtering import FilterSettings
    from .identify import IdentifySettings, identify
    from .outputs import residual_text, write_identification

    model = _model(args)
    recording = Path(args.recording)
    if model is None:
        if not recording.is_dir():
            raise ConfigError("a CSV recording needs --robot or --urdf", "--robot")
        from ..results import SimulationResult

        model = robot_from_metadata(SimulationResult.load(recording).metadata)
    settings = IdentifySettings(filter=FilterSettings(args.cutoff, args.filter_order),
                                coulomb_velocity=args.coulomb_velocity, offset=args.offset,
                                decimation=args.decimate, max_condition=args.max_condition)
    if not (args.coulomb_velocity > 0 and args.cutoff > 0 and args.filter_order >= 1
            and args.decimate >= 0):
        raise ConfigError("--cutoff, --coulomb-velocity and --filter-order must be positive, "
                          "--decimate >= 0", "identify")
    result = identify(model, recording, settings, validation=args.validate)
    out = write_identification(result, args.out)
    print(residual_text(result))
    print(f"wrote {out}/ (model.urdf, friction.toml, identification.json, torque.png); use it "
          f"with 'atc-sim run --identified {out}'")
    return EXIT_OK
