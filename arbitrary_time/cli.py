"""Command line: ``atc-sim COMMAND ...`` (``atc-sim`` alone = ``paper``).

Every command is one entry of :data:`COMMANDS`: its line in ``atc-sim --help`` and where its
parser and its body live. Only the command that runs is imported, so ``--version``,
``--help`` and ``list`` answer without loading matplotlib, the paper or the study.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import os
import signal
import sys
import traceback
import warnings
from pathlib import Path
from typing import Any, Callable, Mapping, NoReturn, Sequence

from .exceptions import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_USAGE,
    ArbitraryTimeError,
    ClaimsFailed,
    ConfigError,
    SimulationError,
    TerminationSignal,
    URDFDefectWarning,
)
from .naming import printable
from .termination import signals_as_interrupts

DEFAULT_PAPER_DIR = "atc-paper"
EXIT_INTERNAL = 1


class UsageError(ArbitraryTimeError):
    """Bad command-line syntax (unknown flag, missing value)."""

    exit_code = EXIT_USAGE


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse would print usage and exit(2)
        raise UsageError(message, f"see '{self.prog} --help'")


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows a flag's default only when it has one (not None, not an off switch)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, argparse.SUPPRESS) or "(default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


# --------------------------------------------------------------------------------------------
class _Removed(argparse.Action):
    """A flag that no longer exists: fail with the replacement."""

    def __init__(self, option_strings, dest, replacement: str = "", **kwargs) -> None:
        self.replacement = replacement
        super().__init__(option_strings, dest, nargs="?", help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        raise UsageError(f"{option_string} was removed; use {self.replacement}",
                         "see 'atc-sim run --help'")


def _add_robot_args(p: argparse.ArgumentParser, required: bool = False) -> None:
    from .cli_options import add_config_flags

    g = p.add_mutually_exclusive_group(required=required)
    g.add_argument("--robot", metavar="NAME", help="registered robot (see 'atc-sim list')")
    g.add_argument("--urdf", metavar="PATH", help="path to a URDF file")
    add_config_flags(p, only=ROBOT_FIELDS)
    p.add_argument("--package-dir", action="append", metavar="DIR", dest="package_dirs",
                   default=argparse.SUPPRESS,
                   help="folder resolving package:// mesh names (repeatable)")
    p.add_argument("--allow-bad-inertia", action=_Retired, help=argparse.SUPPRESS)


ROBOT_FIELDS = ("lock", "strict", "repair_inertia")
"""Configuration fields every command that loads a robot takes as flags."""


class _Retired(argparse.Action):
    """A flag kept for compatibility that has no effect any more (says so once)."""

    def __init__(self, option_strings, dest, **kwargs) -> None:
        super().__init__(option_strings, dest, nargs=0, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        sys.stderr.write("warning: --allow-bad-inertia is retired: defects load by default, "
                         "--strict refuses them, --repair-inertia repairs them\n")


def _add_run_args(p: argparse.ArgumentParser) -> None:
    from .cli_options import add_config_flags
    from .observers import RATE_SOURCES

    _add_robot_args(p)
    p.add_argument("--config", metavar="FILE",
                   help="TOML file (or a run's metadata.json) with the same keys as these flags; "
                        "flags override it")
    add_config_flags(p, only=[f for f in _config_fields() if f not in ROBOT_FIELDS])
    p.add_argument("--rate-source", choices=tuple(RATE_SOURCES),
                   help="shortcut for --observer-param rate_source=NAME (oracle is an ablation "
                        "that reads the true torque)")
    p.add_argument("--scenario", metavar="NAME",
                   help="start from a named contact task (see 'atc-sim list'), built for "
                        "--robot; flags override it")
    p.add_argument("--reference-csv", metavar="PATH",
                   help="CSV trajectory (columns t, one per joint); implies --reference csv")
    for old, new in (("--ee-frame", "--env-param frame=NAME"),
                     ("--contact-kind", "--env-param kind=plane|spring"),
                     ("--contact-stiffness", "--env-param stiffness=K"),
                     ("--contact-damping", "--env-param damping=C")):
        p.add_argument(old, action=_Removed, replacement=new)
    p.add_argument("--out", metavar="DIR",
                   help="output folder, written as one unit and locked while the run lasts "
                        "(default atc-out/<robot>, or atc-out/<robot name>-<hash of the "
                        "URDF's path> for a URDF file)")
    p.add_argument("--html", metavar="FILE", help="also write a single-file HTML replay")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument("--no-ablations", action="store_true",
                   help="do not re-run a failing claim with the ablations that measure its "
                        "cause (sensor, model, discretization, premise); a cause visible "
                        "without a re-run (e.g. the run ends before the bound) is still given")
    add_allow_functions(p)


def add_allow_functions(p: argparse.ArgumentParser) -> None:
    """``--allow-functions``: a configuration's ``function = "module:name"`` may be imported."""
    p.add_argument("--allow-functions", action="store_true",
                   help="let the configuration import and run the Python functions it names "
                        "(function = 'module:name'); without it such a configuration is "
                        "refused. The working folder is not searched: use PYTHONPATH")


def _config_fields() -> list[str]:
    import dataclasses

    from .config import SimulationConfig

    return [f.name for f in dataclasses.fields(SimulationConfig)
            if f.metadata.get("cli") is not False]


def _add_run_parser(sub: Any, formatter: type) -> None:
    run = sub.add_parser("run", formatter_class=formatter, help=COMMANDS["run"].help,
                         description="Simulate one closed-loop run and save result.npz, "
                                     "metadata.json, config.toml and summary.json.")
    _add_run_args(run)
    run.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def _add_list_parser(sub: Any, formatter: type) -> None:
    listing = sub.add_parser("list", formatter_class=formatter, help=COMMANDS["list"].help)
    listing.add_argument("--params", action="store_true",
                         help="also list every parameter with its default and unit")


def _add_check_parser(sub: Any, formatter: type) -> None:
    check = sub.add_parser("check", formatter_class=formatter, help=COMMANDS["check"].help)
    _add_robot_args(check, required=True)
    check.add_argument("--samples", type=int, default=5, help="random states to test")
    check.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def _add_paper_parser(sub: Any, formatter: type) -> None:
    paper = sub.add_parser("paper", formatter_class=formatter, help=COMMANDS["paper"].help)
    paper.add_argument("--out", default=DEFAULT_PAPER_DIR, metavar="DIR",
                       help="output folder for figures, report.md and metrics.json")
    paper.add_argument("--quick", action="store_true",
                       help="shortened horizons and sweep (seconds instead of minutes)")
    paper.add_argument("--workers", type=int, default=2, help="worker processes")
    paper.add_argument("--format", choices=("png", "svg", "pdf"), default="png",
                       help="figure format (each figure's data is saved beside it as CSV)")
    paper.add_argument("--check", action="store_true",
                       help="exit 7 when a claim fails (default: report it and exit 0)")
    paper.add_argument("--results-page", metavar="FILE.md",
                       help="also write the verdicts and their causes as a results page "
                            "(docs/results/...)")
    paper.add_argument("--quiet", action="store_true",
                       help="no progress output; the verdict line is still printed")
    paper.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def _add_study_parser(sub: Any, formatter: type) -> None:
    from .study import command

    command.add_parser(sub, formatter, _add_robot_args)


def _add_excite_parser(sub: Any, formatter: type) -> None:
    from .identification import command

    command.add_excite_parser(sub, formatter, _add_robot_args)


def _add_identify_parser(sub: Any, formatter: type) -> None:
    from .identification import command

    command.add_identify_parser(sub, formatter, _add_robot_args)


def _add_replay_parser(sub: Any, formatter: type) -> None:
    replay = sub.add_parser("replay", formatter_class=formatter, help=COMMANDS["replay"].help)
    replay.add_argument("directory", metavar="DIR", help="a run's output folder")
    replay.add_argument("--html", metavar="FILE",
                        help="write a self-contained HTML file instead of serving live")
    replay.add_argument("--speed", type=float, default=1.0,
                        help="playback speed (1 = real time)")
    replay.add_argument("--ghost", action="store_true", help="also draw q_r as a ghost arm")
    replay.add_argument("--loop", action="store_true", help="loop the live replay forever")
    replay.add_argument("--port", type=int, default=None,
                        help="port of the live viewer on 127.0.0.1 (default: a free one)")
    replay.add_argument("--debug", action="store_true", help="show tracebacks on errors")


def get_argument_parser(commands: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``atc-sim`` parser with its subcommands.

    Args:
        commands: the subcommands whose arguments are built (each imports its module);
            the others are listed by name and help line only. None builds them all.
    """
    parser = _Parser(prog="atc-sim", formatter_class=_Formatter, description=(
        "Sensorless interaction control with arbitrary convergence time "
        "(Yang, Hua and Li, TCAS-II 2022) for any URDF arm.\n\n"
        "  atc-sim                       reproduce the paper's experiment (= atc-sim paper)\n"
        "  atc-sim --urdf arm.urdf       simulate your arm (= atc-sim run --urdf ...)\n"
        "  atc-sim list | check | replay DIR"))
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, command in COMMANDS.items():
        if commands is None or name in commands:
            _resolve(command.add_parser)(sub, _Formatter)
        else:
            sub.add_parser(name, help=command.help, add_help=False)
    return parser


# --------------------------------------------------------------------------------------------
def _config_from_args(args: argparse.Namespace):
    from .cli_options import config_changes, merge_into_table
    from .config import SimulationConfig, load_config_file

    if args.scenario and args.config:
        raise ConfigError("--scenario and --config both give a base configuration", "--scenario")
    if args.scenario:
        from .scenarios import scenario_config

        if args.urdf:
            raise ConfigError("scenarios are built for registered robots (--robot)",
                              "--scenario")
        config = scenario_config(args.scenario, args.robot or "panda")
    else:
        config = load_config_file(args.config) if args.config else SimulationConfig()
    changes = config_changes(args, config)
    if args.robot or args.urdf:
        changes["robot"] = args.robot or os.path.abspath(Path(args.urdf).expanduser())
    if getattr(args, "package_dirs", None):
        changes["package_dirs"] = [*config.package_dirs, *_folders(args.package_dirs)]
    if args.rate_source is not None:
        merge_into_table(changes, config, "observer_params", {"rate_source": args.rate_source})
    if args.reference_csv:
        changes["reference"] = "csv"
        changes["reference_params"] = {"path": os.path.abspath(args.reference_csv)}
    return config.replace(**changes) if changes else config


def _cmd_run(args: argparse.Namespace) -> int:
    from .files import output_lock
    from .naming import default_output_dir
    from .progress import ProgressBar, compile_notice, record_compile_seconds
    from .simulation import build_simulator, robot_from_config

    config = _config_from_args(args)
    model = robot_from_config(config)
    report_robot(model)
    out = Path(args.out) if args.out else \
        default_output_dir(model.name, model.urdf_path if model.entry is None else None)
    html_inside = _html_in_output(args.html, out)
    simulator = build_simulator(config, model)  # refuses oversized or meaningless runs
    compiling = compile_notice(enabled=not args.quiet)
    bar = ProgressBar(f"simulating {printable(model.name)}", simulator.n_steps,
                      enabled=not args.quiet, unit="step")
    with output_lock(out):
        try:
            result = simulator.run(progress=bar)
        except SimulationError as exc:
            bar.close()
            if exc.result is not None:
                _save_run(exc.result, config, model, out, args.html, html_inside)
                sys.stderr.write(f"partial result ({exc.result.status}) saved to "
                                 f"{printable(out)}\n")
            raise
        finally:
            bar.close()
        if compiling:
            record_compile_seconds(bar.warmup_seconds)
        summary = _save_run(result, config, model, out, args.html, html_inside,
                            ablate=not args.no_ablations, quiet=args.quiet)
    if not args.quiet:
        _print_summary(summary, result, out, args.html)
    _warn_joint_ranges(summary["joint_limits"], result)
    return EXIT_OK


def _warn_joint_ranges(found: Mapping[str, Any], result) -> None:
    """One ``warning:`` line on stderr per joint that the run took beyond its URDF range."""
    from .joint_ranges import format_excursions

    for line in format_excursions(dict(found), result["t"] if result.n_samples else None):
        sys.stderr.write(f"warning: {printable(line)}: the model's limits are not enforced, "
                         "the run is outside what the URDF describes\n")


def _html_in_output(html: str | None, out: Path) -> str | None:
    """The name of ``--html`` when it goes inside the run's folder (written with the run as
    one unit), None when it is elsewhere; refuses a path that would overwrite a run file or
    go into a subfolder of the run's folder.
    """
    from .results import RUN_FILES

    if not html:
        return None
    path, folder = Path(html).absolute(), out.absolute()
    if path == folder or folder in path.parents and path.parent != folder:
        raise ConfigError("--html may not be the output folder or inside a subfolder of it",
                          str(html))
    if path.parent != folder:
        return None
    if path.name in RUN_FILES or path.name.startswith("."):
        raise ConfigError(f"--html would overwrite the run's own {path.name}", str(html))
    return path.name


def _save_run(result, config, model, out: Path, html: str | None,
              html_inside: str | None, ablate: bool = False,
              quiet: bool = True) -> dict[str, Any]:
    """Save the run's files as one unit (result, metadata, config, summary, inner HTML);
    every failing claim first gets its cause (``ablate``: re-run once per ablation when no
    visible cause explains it; otherwise its cause says it was not measured and why).
    """
    from .causes import attach_run_causes
    from .config import to_toml
    from .joint_ranges import excursions
    from .metrics import summarize

    summary = summarize(result)
    not_measured = None if ablate else \
        "run without --no-ablations to re-run it with each ablation (sensor, model, " \
        "discretization, premise)"
    if result.status != "completed":
        not_measured = f"the run did not complete ({result.status}); no ablation is re-run"
    attach_run_causes(summary, config, None if quiet else
                      lambda what: print(f"a claim fails: re-running with {what}",
                                         file=sys.stderr), not_measured=not_measured)
    summary["status"] = result.status
    summary["saturated_steps"] = result.metadata.get("saturated_steps", 0)
    summary["oracle"] = bool(result.metadata.get("observer", {}).get("oracle"))
    robot = result.metadata.get("robot", {})
    summary["urdf_defects"] = [d["text"] for d in robot.get("defects", [])]
    summary["inertia_repairs"] = [r["link"] for r in robot.get("repairs", [])]
    summary["joint_limits"] = excursions(model, result["q"]) if "q" in result else {}
    extra = {"config.toml": to_toml(config).encode(),
             "summary.json": (json.dumps(summary, indent=2, sort_keys=True) + "\n").encode()}
    page = _html_page(result, model) if html and result.n_samples else None  # 0: nothing to show
    if page is not None and html_inside:
        extra[html_inside] = page.encode("utf-8")
    result.save(out, extra)
    if page is not None and not html_inside:
        from .files import atomic_write

        atomic_write(str(html), page)
    return summary


def _html_page(result, model) -> str:
    from .visualization import replay_html

    return replay_html(model, result["t"], result["q"], notes=_range_notes(result, model),
                       **_replay_extras(result, model))


def _range_notes(result, model) -> list[str]:
    """One line per joint that the run took beyond its URDF range."""
    from .joint_ranges import excursions, format_excursions

    return format_excursions(excursions(model, result["q"]), result["t"])


def _print_summary(summary: dict[str, Any], result, out: Path, html: str | None) -> None:
    meta = result.metadata
    obs = meta.get("observer", {})
    label = " [ORACLE ABLATION: reads the true torque]" if obs.get("oracle") else ""
    print(f"robot {printable(meta['robot']['name'])} (nv = {meta['robot']['nv']}), observer "
          f"{obs.get('name')}{label}, controller {meta.get('controller', {}).get('name')}")
    for key, s in summary["settling"].items():
        band = f"{s['band']:g} {s['unit']}".rstrip()
        settled = f"stays below {band} from {s['measured_s']:.3f} s on" \
            if s["measured_s"] is not None else f"has not settled below {band} by the end"
        verdict = "the run ends before it" if s["run_ends_before_bound"] else \
            {True: "PASS", False: "FAIL", None: ""}[s["pass"]]
        if s.get("cause"):
            verdict += ": " + "; ".join(s["cause"])
        measured = s.get("diagnosis") if not s.get("cause") else None
        if measured:
            verdict += f"; cause: {measured['label']}"
        premise = ", from t = 0: assumes an exact estimate from the start" \
            if s.get("mode") == "exact_start" else ""
        bound = "" if s["bound_s"] is None else \
            f" (bound {s['bound_s']:.3f} s{premise}: {verdict})"
        print(f"  {key:11s} {settled}{bound}")
        for line in (measured or {}).get("lines", []):
            print(f"  {'':13s}- {line}")
        theorem = summary.get("theorem", {}).get(key)
        if theorem is not None:
            word = {True: "PASS", False: "FAIL", None: "not judged"}[theorem["pass"]]
            cause = theorem.get("cause")
            why = f"; cause: {cause['label']}" if cause else ""
            print(f"  {'':11s} under the theorem's premise ({theorem['segments_passed']} of "
                  f"{theorem['segments_judged']} segments between contact switches hold): "
                  f"{word}{why}")
            for line in (cause or {}).get("lines", []):
                print(f"  {'':13s}- {line}")
    print(f"  peak |tau| = {summary['peak_torque'] or 0.0:.4g} N m; saturated steps: "
          f"{meta.get('saturated_steps', 0)}")
    print(f"results in {printable(out)}/ (result.npz, metadata.json, config.toml, "
          f"summary.json)")
    if html:
        print(f"replay in {printable(html)}")


def _cmd_list(args: argparse.Namespace) -> int:
    from .controllers import ADMITTANCE_MODELS, CONTROLLERS
    from .environments import ENVIRONMENTS
    from .observers import OBSERVERS, RATE_SOURCES
    from .references import REFERENCES
    from .robots import ROBOTS
    from .scenarios import DESCRIPTIONS

    print("robots:")
    for name, entry in ROBOTS.items():
        print(f"  {name:20s} {entry.description}")
    print("rate sources (observer arbitrary_time, --rate-source):")
    for name, source in RATE_SOURCES.items():
        print(f"  {name:20s} {source.description}")
    from .plant_model import PlantParams
    from .sensors import SensorParams

    class _Section:  # a parameter table listed like a block
        def __init__(self, description: str, params: type) -> None:
            self.description, self.Params = description, params

    sections: list[tuple[str, Mapping[str, Any]]] = [
        ("observers (--observer-param)", OBSERVERS),
        ("controllers (--controller-param)", CONTROLLERS),
        ("admittance models (--admittance-model, --admittance-param)", ADMITTANCE_MODELS),
        ("environments (--env-param)", ENVIRONMENTS),
        ("references (--reference-param)", REFERENCES),
        ("plant and sensors ([plant] --plant-param, [sensor] --sensor-param)",
         {"plant": _Section("how the simulated arm differs from the model", PlantParams),
          "sensor": _Section("encoders, noise, delays", SensorParams)})]
    for title, registry in sections:
        print(f"{title}:")
        for name, cls in registry.items():
            print(f"  {name:20s} {cls.description}")
            if args.params:
                for key, default, unit, doc in cls.Params.describe():
                    value = list(default) if isinstance(default, tuple) else default
                    unit = f" [{unit}]" if unit else ""
                    print(f"      {key} = {value!r}{unit}  {doc}")
    if args.params:
        from .drive_presets import describe_presets

        print("drive presets ([sensor] preset = NAME, --sensor-param preset=NAME; explicit "
              "keys win):")
        print("\n".join(describe_presets()))
    print("scenarios (--scenario, on --robot):")
    for name, text in DESCRIPTIONS.items():
        print(f"  {name:20s} {text}")
    return EXIT_OK


def _cmd_check(args: argparse.Namespace) -> int:
    from .check import check_robot, format_report, require_pass
    from .model import load_robot

    source = args.robot or args.urdf
    model = load_robot(source, lock=getattr(args, "lock", None),
                       strict=getattr(args, "strict", False),
                       repair_inertia=getattr(args, "repair_inertia", False),
                       package_dirs=_folders(getattr(args, "package_dirs", ())))
    report = check_robot(model, samples=args.samples)
    print(format_report(report))
    require_pass(report)
    return EXIT_OK


def _cmd_paper(args: argparse.Namespace) -> int:
    from .paper import run_paper
    from .progress import ProgressBar, compile_notice

    compile_notice(enabled=not args.quiet)
    with ProgressBar("paper", 100, enabled=not args.quiet, unit="%") as bar:

        def progress(label: str, fraction: float) -> None:
            bar.describe(f"paper: {label}")
            bar(round(100 * fraction, 1))

        outputs = run_paper(Path(args.out), quick=args.quick, progress=progress,
                            workers=args.workers, figure_format=args.format)
    if not args.quiet:
        print(f"report:  {outputs.report}")
        print(f"metrics: {outputs.metrics}")
        for name, path in outputs.figures.items():
            print(f"figure:  {path}")
    if args.results_page:
        from .files import atomic_write, read_text_bounded
        from .paper.report import verdict_page
        from .results import MAX_METADATA_BYTES

        metrics = json.loads(read_text_bounded(outputs.metrics, MAX_METADATA_BYTES,
                                               "metrics.json"))
        command = "atc-sim " + " ".join(sys.argv[1:])
        atomic_write(Path(args.results_page), verdict_page(metrics, command))
    print("all claims PASS" if outputs.passed else f"some claims FAIL (see {outputs.report})")
    if args.check and not outputs.passed:
        raise ClaimsFailed("a claim of the reproduction failed", str(outputs.report))
    return EXIT_OK


def _replay_extras(result, model) -> dict[str, Any]:
    import numpy as np

    from .wrench import estimated_contact_force

    extras: dict[str, Any] = {}
    if "q_r" in result:
        extras["q_ghost"] = result["q_r"]
    if "f_ext" in result and "contact_point" in result:
        points = result["contact_point"]
        if "f_hat" in result:  # the in-loop estimate at the contact frame
            hat = np.asarray(result["f_hat"])[:, :3]
        else:
            frame = result.metadata.get("config", {}).get("environment_params", {}).get("frame")
            hat = estimated_contact_force(model, result["q"], result["tau_ext_hat"],
                                          frame or model.default_ee_frame())
        extras["forces"] = {"true": (points, result["f_ext"]),
                            "estimated": (points, np.asarray(hat))}
        if "f_tangent" in result:  # a MuJoCo plant's friction, part of the true force
            extras["forces"]["friction"] = (points, result["f_tangent"])
    config = result.metadata.get("config", {})
    if config.get("environment") == "contact":
        from .environments import EndEffectorContact

        env = EndEffectorContact(model, config.get("environment_params", {}))
        if env.params.kind == "plane":
            extras["plane"] = (env.point, env.normal)
    return extras


def _cmd_replay(args: argparse.Namespace) -> int:
    from .replay_source import load_for_replay
    from .visualization import replay_live, write_html

    if args.html:
        _html_in_output(args.html, Path(args.directory))  # never over the run's own files
    result, model = load_for_replay(args.directory)
    report_robot(model)
    notes = _range_notes(result, model)
    for line in notes:
        sys.stderr.write(f"warning: {printable(line)}\n")
    extras = _replay_extras(result, model)
    if not args.ghost:
        extras.pop("q_ghost", None)
    if args.html:
        path = write_html(args.html, model, result["t"], result["q"], notes=notes, **extras)
        print(f"wrote {printable(path)}")
        return EXIT_OK
    try:
        replay_live(model, result["t"], result["q"], speed=args.speed, loop=args.loop,
                    port=args.port, on_ready=lambda url: print(
                        f"viewer at {url} (Ctrl-C stops it)", flush=True), **extras)
    except KeyboardInterrupt:  # the way to quit the viewer, not an error
        print("viewer stopped", flush=True)
    return EXIT_OK


REPAIR_HINT = "--repair-inertia makes them consistent (smallest change), --strict refuses them"


def report_robot(model) -> None:
    """Print the robot's URDF defects (one line each) and its inertia repairs on stderr."""
    from .inertia_repair import format_repairs

    repaired = {r.link for r in model.repairs}
    left = [d for d in model.defects if d.link not in repaired]
    for defect in left:
        sys.stderr.write(f"warning: URDF defect: {printable(defect)}\n")
    if left:
        sys.stderr.write(f"warning: {len(left)} URDF defect(s) simulated as written: "
                         f"{REPAIR_HINT}\n")
    if model.undriven_joints:
        from .model import undriven_message

        sys.stderr.write(f"warning: {printable(undriven_message(model.undriven_joints))}\n")
    if model.repairs:
        sys.stderr.write(f"repaired the inertia of {len(model.repairs)} link(s) "
                         f"(--repair-inertia):\n{format_repairs(model.repairs)}\n")


def _folders(paths) -> list[str]:
    return [os.path.realpath(Path(p).expanduser()) for p in paths or ()]  # a loop: as given


@dataclasses.dataclass(frozen=True)
class Command:
    """One ``atc-sim`` subcommand.

    Attributes:
        help: its line in ``atc-sim --help``.
        add_parser: ``f(subparsers, formatter_class)`` that adds the subparser named like the
            command, or ``"module:function"`` naming it (imported only when it is needed).
        run: ``f(args) -> exit code``, or ``"module:function"``.
    """

    help: str
    add_parser: Callable[[Any, type], None] | str
    run: Callable[[argparse.Namespace], int] | str


def _resolve(target: Callable[..., Any] | str) -> Callable[..., Any]:
    """A callable, or the one a ``"module:function"`` string names (importing the module)."""
    if callable(target):
        return target
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


COMMANDS: dict[str, Command] = {
    "run": Command("simulate one configuration", _add_run_parser, _cmd_run),
    "list": Command("registered robots, observers, controllers, environments",
                    _add_list_parser, _cmd_list),
    "check": Command("dynamics doctor: joints, mass, meshes, identity residuals",
                     _add_check_parser, _cmd_check),
    "paper": Command("reproduce the paper's Section IV (Figs. 2-5) with a report",
                     _add_paper_parser, _cmd_paper),
    "study": Command("robustness study: model error, sensors, delay, control rate",
                     _add_study_parser, "arbitrary_time.study.command:run"),
    "replay": Command("meshcat replay of a saved run (live on 127.0.0.1, or --html)",
                      _add_replay_parser, _cmd_replay),
    "export": Command("a saved run as CSV",
                      "arbitrary_time.export:add_parser", "arbitrary_time.export:run"),
    "plot": Command("standard figures of a saved run (and their data as CSV)",
                    "arbitrary_time.plotting:add_parser", "arbitrary_time.plotting:run"),
    "sweep": Command("many runs over axes of the configuration, resumable",
                     "arbitrary_time.sweep.command:add_sweep_parser",
                     "arbitrary_time.sweep.command:cmd_sweep"),
    "certify": Command("settling-time certificate over many random starts",
                       "arbitrary_time.sweep.command:add_certify_parser",
                       "arbitrary_time.sweep.command:cmd_certify"),
    "excite": Command("an exciting trajectory for identification", _add_excite_parser,
                      "arbitrary_time.identification.command:cmd_excite"),
    "identify": Command("identify base parameters and friction from a recording",
                        _add_identify_parser,
                        "arbitrary_time.identification.command:cmd_identify"),
}
"""Every subcommand, in the order ``--help`` lists them; adding one is one entry here."""


def _normalize(argv: list[str]) -> list[str]:
    """No arguments: the paper; no subcommand but options: run."""
    if not argv:
        return ["paper"]
    first = next((a for a in argv if a != "--debug"), None)
    if first is None:
        return argv + ["paper"]
    if first in COMMANDS or first in ("-h", "--help", "--version"):
        return argv
    return ["run", *argv]


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Print a warning as one line ``warning: <message>`` (no source line, no file path)."""
    text = " ".join(str(message).split())
    (file or sys.stderr).write(f"warning: {text}\n")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``atc-sim``; returns the exit code (see the README's table)."""
    argv = _normalize(list(sys.argv[1:] if argv is None else argv))
    with warnings.catch_warnings():
        if "--debug" not in argv:
            warnings.showwarning = _show_warning
        warnings.simplefilter("ignore", URDFDefectWarning)  # report_robot prints them
        return _main(argv)


def _main(argv: list[str]) -> int:
    debug = "--debug" in argv
    try:
        with signals_as_interrupts():
            chosen = next((a for a in argv if a != "--debug"), None)
            parser = get_argument_parser([chosen] if chosen in COMMANDS else [])
            args = parser.parse_args(argv)
            if args.version:
                from . import __version__

                print(f"atc-sim (arbitrary-time) {__version__}")
                return EXIT_OK
            if getattr(args, "allow_functions", False):
                from .user_functions import allow_imports

                allow_imports()
            return _resolve(COMMANDS[args.command].run)(args)
    except ArbitraryTimeError as exc:
        if debug:
            traceback.print_exc()
        where = f" ({exc.where})" if exc.where else ""
        sys.stderr.write(printable(f"error: {exc.what}{where}") + "\n")
        return exc.exit_code
    except TerminationSignal as exc:
        sys.stderr.write(f"error: terminated by {signal.Signals(exc.signum).name}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return EXIT_INTERRUPTED
    except Exception as exc:  # a bug: say so in one line, trace only with --debug
        if debug:
            traceback.print_exc()
        sys.stderr.write(printable(f"error: internal error {type(exc).__name__}: {exc}") +
                         " (rerun with --debug for a traceback)\n")
        return EXIT_INTERNAL

