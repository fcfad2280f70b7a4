"""atc-sim certify: the shipped specs, the judgement (like the paper's sweep claims), exit 7."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from arbitrary_time.cli import main
from arbitrary_time.config import load_config_file
from arbitrary_time.exceptions import EXIT_CLAIMS_FAILED, EXIT_OK
from arbitrary_time.model import load_robot
from arbitrary_time.paper.experiments import Plan, paper_config, sweep_initial_conditions
from arbitrary_time.results import SimulationResult
from arbitrary_time.sweep.certify import (
    Bounds,
    certificate_spec,
    ic_claims,
    shipped_spec,
    worst_index,
)

ROOT = Path(__file__).resolve().parent.parent
BOUNDS = Bounds(t_ec=3.0, t_ec2=1.5, t_o2=1.0)


def row(e1, s_ec, s_bound=1.4, status="completed", t0=0.2, cascade=None):
    """One start: from t = 0 as given; under the cascade the same settling counted from
    t0 (``cascade``: its verdict, default inside).
    """
    def after(x):
        return None if x is None else x - t0

    return {"status": status,
            "e1": {"settling_s": e1, "bound_s": 3.0,
                   "pass": e1 is not None and e1 <= 3.0 and status == "completed"},
            "s_ec": {"settling_s": s_ec, "bound_s": s_bound,
                     "pass": s_ec is not None and s_ec <= s_bound and status == "completed"},
            "force_error": {"settling_s": 0.5, "bound_s": 1.0, "pass": True},
            "theorem": {"e1": {"pass": True, "after_t0_s": after(e1), "t0_s": t0},
                        "s_ec": {"pass": cascade, "after_t0_s": after(s_ec), "t0_s": t0},
                        "force_error": {"pass": True, "after_t0_s": t0}}}


def claims_by_id(rows):
    return {c["id"]: c for c in ic_claims(rows, BOUNDS)}


def test_claims_pass_only_when_every_start_is_inside():
    x = ".exact_start"  # from t = 0
    good = claims_by_id([row(1.2, 1.1), row(1.36, 1.3)])
    assert good["sweep.e1_max" + x]["pass"] and good["sweep.e1_max" + x]["measured_s"] == 1.36
    assert good["sweep.s_ec_each" + x]["passed_samples"] == 2
    assert good["sweep.s_ec_each" + x]["pass"]
    late = claims_by_id([row(1.2, 1.1), row(3.2, 1.3)])
    assert not late["sweep.e1_max" + x]["pass"]
    assert late["sweep.e1_max" + x]["worst_sample"] == 1
    # s_ec inside T_ec2 but outside its own (smaller) Lemma-1 bound: only the per-start claim fails
    own = claims_by_id([row(1.2, 1.45, s_bound=1.4)])
    assert own["sweep.s_ec_max" + x]["pass"] and not own["sweep.s_ec_each" + x]["pass"]
    never = claims_by_id([row(1.2, 1.1), row(None, 1.1)])
    assert not never["sweep.e1_max" + x]["pass"]
    assert never["sweep.e1_max" + x]["unsettled"] == 1
    failed = claims_by_id([row(1.2, 1.1), row(None, None, status="failed")])
    assert not failed["sweep.e1_max" + x]["pass"] and not failed["sweep.s_ec_each" + x]["pass"]


def test_cascade_claims_count_from_t0_and_leave_unjudged_starts_out():
    # 3.2 s from t = 0 misses T_ec1 + T_ec2 = 3 s; counted from t0 = 0.5 s it is 2.7 s
    c = claims_by_id([row(1.2, 1.1, cascade=True), row(3.2, 1.6, t0=0.5, cascade=True)])
    assert not c["sweep.e1_max.exact_start"]["pass"] and c["sweep.e1_max"]["pass"]
    assert c["sweep.e1_max"]["measured_s"] == pytest.approx(2.7)
    assert not c["sweep.s_ec_max.exact_start"]["pass"] and c["sweep.s_ec_max"]["pass"]
    assert c["sweep.s_ec_each"]["pass"] and c["sweep.s_ec_each"]["passed_samples"] == 2
    # a start whose premise is not met (None) is not judged; a start outside (False) fails
    c = claims_by_id([row(1.2, 1.1, cascade=True), row(1.2, 1.1, cascade=None)])
    assert c["sweep.s_ec_each"]["pass"] and c["sweep.s_ec_each"]["not_judged"] == 1
    c = claims_by_id([row(1.2, 1.1, cascade=True), row(1.2, 1.1, cascade=False)])
    assert not c["sweep.s_ec_each"]["pass"] and c["sweep.s_ec_each"]["failing_samples"] == [1]
    assert not claims_by_id([row(1.2, 1.1, cascade=None)])["sweep.s_ec_each"]["pass"]


def test_worst_start_is_the_farthest_from_its_bound():
    rows = [row(1.2, 1.1, s_bound=1.45), row(1.3, 1.0, s_bound=1.0), row(1.1, 0.9)]
    assert worst_index(rows, "e1") == 1
    assert worst_index(rows, "s_ec") == 1  # 1.0 / 1.0 beats 1.1 / 1.45
    rows.append(row(None, 1.0))
    assert worst_index(rows, "e1") == 3


def test_shipped_twolink_spec_is_the_paper_experiment_from_1000_starts():
    spec = certificate_spec(shipped_spec("twolink"))
    assert len(spec.points) == 1000
    assert spec.base.duration >= Bounds.of(spec.base).t_ec + 1.0  # 1 s past T_ec1 + T_ec2
    paper = paper_config(spec.base.duration).to_dict()
    base = spec.base.to_dict()
    assert {k: v for k, v in base.items() if k != "q0"} == \
        {k: v for k, v in paper.items() if k != "q0"}
    model = load_robot("twolink")
    q0 = np.array([p.config.q0 for p in spec.points])
    assert np.all(q0 >= model.lower_limit) and np.all(q0 <= model.upper_limit)
    # a reduced certificate is the first N starts of the full one (their runs are shared)
    reduced = certificate_spec(shipped_spec("twolink"), samples=5)
    assert [p.config for p in reduced.points] == [p.config for p in spec.points[:5]]
    panda = certificate_spec(shipped_spec("panda"))
    assert len(panda.points) >= 100 and panda.base.robot == "panda"


def test_paper_sweep_draws_from_the_same_machinery():
    plan = Plan.make(quick=True)
    model = load_robot("twolink")
    rng = np.random.default_rng(plan.sweep_seed)
    legacy = np.array([model.random_configuration(rng) for _ in range(plan.sweep_samples)])
    assert np.array_equal(sweep_initial_conditions(plan), legacy)


def test_certify_passes_on_two_starts_and_saves_the_worst_for_replay(tmp_path, capsys):
    out = tmp_path / "cert"
    code = main(["certify", "--samples", "2", "--out", str(out), "--workers", "1", "--quiet",
                 "--check"])
    text = capsys.readouterr().out
    cert = json.loads((out / "certificate.json").read_text())
    assert code == EXIT_OK and cert["passed"], text
    assert "certificate HOLDS" in text and cert["starts"] == 2
    assert cert["fraction_inside"]["e1"] == 1.0
    worst = cert["worst"]["e1"]
    assert worst["settling_s"] == max(r["e1"]["settling_s"] for r in
                                      [json.loads(p.read_text())["metrics"]
                                       for p in out.glob("runs/*/outcome.json")])
    replay = SimulationResult.load(worst["replay"])
    assert "q" in replay and math.isclose(replay["t"][-1], 4.0, abs_tol=2e-3)
    config = load_config_file(out / "worst" / "e1" / "config.toml")
    assert list(config.q0) == worst["values"]["q0"]
    assert (out / "certificate.png").stat().st_size > 0 and (out / "summary.csv").exists()


def test_certify_check_exits_7_when_the_horizon_is_too_short(tmp_path, capsys):
    spec = tmp_path / "short.toml"
    spec.write_text(shipped_spec("twolink").read_text().replace("duration = 4.0",
                                                                "duration = 0.2"))
    args = ["certify", "--spec", str(spec), "--samples", "2", "--out", str(tmp_path / "c"),
            "--workers", "1", "--quiet"]
    # a fresh interpreter: `certify` is the first thing it imports
    proc = subprocess.run([sys.executable, "-m", "arbitrary_time", *args, "--check"],
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == EXIT_CLAIMS_FAILED, proc.stderr
    assert "certificate FAILS" in proc.stdout and proc.stderr.startswith("error:")
    assert main(args) == EXIT_OK
    assert "2 stored earlier" in capsys.readouterr().out


@pytest.mark.parametrize("args", [["--robot", "ur5"], ["--samples", "0"]])
def test_certify_bad_arguments(args, tmp_path, capsys):
    assert main(["certify", *args, "--out", str(tmp_path / "x")]) in (2, 3)
    assert capsys.readouterr().err.startswith("error:")


@pytest.mark.parametrize("robot, example_file, observer", [
    ("twolink", "certify_implicit_gain.toml", {"implicit_gain_update": True}),
    ("panda", "certify_panda_implicit_oracle.toml",
     {"implicit_injection": True, "implicit_gain_update": True, "rate_source": "oracle"})])
def test_certify_examples_are_the_shipped_certificates_with_observer_changes(
        robot, example_file, observer):
    import tomllib

    root = Path(__file__).resolve().parent.parent
    shipped = tomllib.loads((root / f"arbitrary_time/sweep/specs/certify_{robot}.toml")
                            .read_text())
    example = tomllib.loads((root / "examples" / example_file).read_text())
    assert example["base"].pop("observer_params") == observer
    assert example["sweep"].pop("name") != shipped["sweep"].pop("name")
    assert example == shipped
