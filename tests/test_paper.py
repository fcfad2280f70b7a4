"""The paper reproduction (``arbitrary_time.paper``): outputs, consistency and key claims.

One quick reproduction (3 s runs, a 5-sample sweep) runs once per module. Its claims are
checked against the designed bounds and against the independent numerical reference of
paper-notes §12 (numpy, analytic Set A model, h = 1e-4), within the tolerances stated below.
"""

from __future__ import annotations

import csv
import json
import re
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest

from arbitrary_time.config import SimulationConfig
from arbitrary_time.exceptions import ConfigError, OutputLocked, SimulationError
from arbitrary_time.files import staged_directory
from arbitrary_time.metrics import bound_for, first_entry, switch_mask, switch_times
from arbitrary_time.paper import PaperOutputs, run_paper
from arbitrary_time.paper.experiments import Job, base_rho, paper_config, run_jobs
from arbitrary_time.paper.figures import fig5
from arbitrary_time.paper.scalar import T_C, run_scalar_test
from arbitrary_time.results import SimulationResult
from arbitrary_time.scenarios import CONTACT_OBSERVER
from arbitrary_time.simulation import simulate

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MIN_PNG_BYTES = 10_000
MIN_PIXELS = 400  # each side
TIME_TOLERANCE = 0.05  # [s] against paper-notes §12's reference settling times
TORQUE_TOLERANCE = 0.05  # relative, against paper-notes §12's peak torques
# paper-notes §12 reference: |e1| < 1e-3 and s_ec < 1e-3 settling times [s], peak |tau| [N m].
REFERENCE_E1 = {"1/7": 0.72, "1/5": 0.93, "1/3": 1.26, "1/2": 1.49}
REFERENCE_S_EC = 1.22
REFERENCE_PEAK_TORQUE = {"base": 307.0, "fast_tec": 5.7e3}
ROW = re.compile(r"^\| `([^`]+)` \|.*\| (PASS|FAIL|n/a) \|$")


@pytest.fixture(scope="module")
def paper(tmp_path_factory) -> tuple[PaperOutputs, dict, list[tuple[str, float]]]:
    """One quick reproduction: its outputs, parsed metrics.json and progress calls."""
    calls: list[tuple[str, float]] = []
    out = run_paper(tmp_path_factory.mktemp("paper"), quick=True,
                    progress=lambda label, fraction: calls.append((label, fraction)))
    return out, json.loads(out.metrics.read_text()), calls


def test_reproduction_folder_is_one_published_unit(paper):
    out, metrics, _ = paper
    folder = out.report.parent
    files = sorted(p.name for p in folder.iterdir() if p.name != ".published")
    assert json.loads((folder / ".published").read_text()) == files
    assert {"report.md", "metrics.json"} <= set(files)
    assert {p.name for p in out.figures.values()} <= set(files)
    assert [p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}")] \
        == [f".{folder.name}.lock"]  # no staging folder is left beside it


def test_failed_reproduction_leaves_the_previous_one_whole(tmp_path, monkeypatch):
    import arbitrary_time.paper.pipeline as pipeline

    folder = tmp_path / "paper"
    with staged_directory(folder) as stage:  # a previous reproduction
        (stage / "report.md").write_text("previous")

    def crash(*args, **kwargs):
        raise KeyboardInterrupt  # Ctrl-C while the runs are going

    monkeypatch.setattr(pipeline, "run_jobs", crash)
    with pytest.raises(KeyboardInterrupt):
        run_paper(folder, quick=True)
    assert (folder / "report.md").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".paper.lock", "paper"]


def test_second_reproduction_into_a_folder_in_use_is_refused(tmp_path):
    folder = tmp_path / "paper"
    holder = subprocess.Popen(  # another process holds the folder's lock
        [sys.executable, "-c", "import sys, time\nfrom arbitrary_time.files import output_lock\n"
         f"with output_lock({str(folder)!r}):\n    print('held', flush=True)\n"
         "    time.sleep(120)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(OutputLocked):
            run_paper(folder, quick=True)
    finally:
        holder.kill()
        holder.wait()
    assert not folder.exists()


@pytest.fixture(scope="module")
def claims(paper) -> dict[str, dict]:
    """The quick run's claims by id."""
    return {c["id"]: c for c in paper[1]["claims"]}


# --------------------------------------------------------------------------------------------
def test_every_figure_is_a_sensible_png(paper):
    out, metrics, _ = paper
    expected = {"fig2", "fig3", "fig4", "fig5", "fig_momentum_observer"}
    assert expected <= set(out.figures)
    assert set(metrics["figures"]) == set(out.figures)
    for name, path in out.figures.items():
        data = path.read_bytes()
        assert data[:8] == PNG_SIGNATURE, name
        assert len(data) > MIN_PNG_BYTES, name
        image = mpimg.imread(path)
        assert image.ndim == 3 and min(image.shape[:2]) >= MIN_PIXELS, name
        assert np.ptp(image[..., :3]) > 0, f"{name} is a blank image"


def test_every_figure_has_its_data_beside_it(paper):
    out, _, _ = paper
    for name, path in out.figures.items():
        with path.with_suffix(".csv").open() as fh:
            rows = list(csv.DictReader(fh))
        assert rows and set(rows[0]) == {"panel", "series", "kind", "x", "y"}, name
        assert any(r["kind"] == "line" for r in rows), name
        assert all(r["kind"] in ("line", "bar", "vline", "hline") for r in rows), name


def test_report_verdicts_agree_with_metrics(paper):
    out, metrics, _ = paper
    text = out.report.read_text()
    from_report = {m.group(1): m.group(2) for line in text.splitlines()
                   if (m := ROW.match(line))}
    verdict = {True: "PASS", False: "FAIL", None: "n/a"}
    from_json = {c["id"]: verdict[c["pass"]] for c in metrics["claims"]}
    assert from_report == from_json
    overall = "PASS" if metrics["passed"] else "FAIL"
    assert f"**Overall: {overall}:" in text
    # the controller claims from t = 0 assume an exact estimate: beside the overall verdict
    assert out.passed == metrics["passed"] == all(
        c["pass"] is not False for c in metrics["claims"] if not c["id"].endswith(".exact_start"))
    assert "the same from t = 0 (assumes an exact estimate from the start" in text


def test_runs_that_leave_their_joint_range_are_not_judged(paper):
    _, metrics, _ = paper
    robots = {r["run"]: r for r in metrics["robots"]}
    for c in metrics["claims"]:
        run = robots.get(c.get("experiment"))
        if run is None:
            continue
        if run["joints_out_of_range"]:
            assert c["pass"] is None and "left the URDF range" in c["not_applicable"]
            assert c["measured_pass"] in (True, False)
        else:
            assert c["pass"] in (True, False) and "not_applicable" not in c
    # measured: the paper's anti-restoring spring throws Panda's wrist out of its range
    assert robots["panda_joint_spring"]["joints_out_of_range"]


def test_s_ec_and_force_verdicts_at_two_bands(paper):
    out, metrics, _ = paper
    text = out.report.read_text()
    for c in metrics["claims"]:
        if c["kind"] == "settling" and c.get("quantity") in ("s_ec", "force_error"):
            assert [b["band"] for b in c["at_bands"]] == [1e-3, 1e-4], c["id"]
            tighter = c["at_bands"][1]["measured_s"]
            looser = c["at_bands"][0]["measured_s"]
            assert tighter is None or (looser is not None and tighter >= looser), c["id"]
            assert f"`{c['id']}`" in text
    assert "at band 0.001: " in text and ", 0.0001: " in text


def test_fig5_states_the_peak_efforts(paper):
    _, metrics, _ = paper
    claims = {c["id"]: c for c in metrics["claims"]}
    peaks = metrics["scalar_test"]["peak_abs_u"]
    assert claims["fig5a.ours"]["peak_abs_u"] == peaks["ours"]
    assert claims["fig5a.predefined"]["peak_abs_u"] == peaks["predefined"]
    effort = claims["fig5b.same_effort"]  # e(0) is not given: not applicable, numbers kept
    assert effort["pass"] is None and "does not give e(0)" in effort["not_applicable"]
    assert effort["measured_pass"] == (abs(peaks["ours"] - peaks["predefined"])
                                       <= 0.1 * max(peaks.values()))


def test_default_run_is_not_the_oracle(paper):
    _, metrics, _ = paper
    default = metrics["default_observer"]
    assert default["oracle"] is False and default["rate_source"] != "oracle"
    runs = {r["run"]: r for r in metrics["runs"]}
    assert runs["base"]["oracle"] is False
    assert runs["oracle"]["oracle"] is True and "ABLATION" in runs["oracle"]["description"]
    assert not any(c.get("experiment") == "oracle" for c in metrics["claims"])


def test_progress_reaches_one(paper):
    _, _, calls = paper
    fractions = [f for _, f in calls]
    assert fractions == sorted(fractions)
    assert all(0.0 <= f <= 1.0 for f in fractions) and fractions[-1] == 1.0


def test_progress_moves_before_the_first_run_is_done(paper):
    """The pool's workers count their steps: the bar moves from the first poll on."""
    _, _, calls = paper
    first_done = next(i for i, (label, _) in enumerate(calls) if "done" in label)
    assert any(0.0 < f for _, f in calls[:first_done])


def test_run_jobs_in_this_process_reports_steps_and_raises_a_failed_run(monkeypatch):
    from arbitrary_time.sweep import executors

    monkeypatch.setattr(executors, "POLL_INTERVAL", 0.05)
    calls: list[tuple[str, float]] = []
    jobs = [Job("a", paper_config(1.0), ("t", "e1")), Job("b", paper_config(0.5), ("t",))]
    outputs = run_jobs(jobs, workers=1, progress=lambda *call: calls.append(call),
                       done_weight=0.9)
    assert sorted(outputs) == ["a", "b"] and sorted(outputs["a"].arrays) == ["e1", "t"]
    assert outputs["a"].result()["t"][-1] == pytest.approx(1.0, abs=0.01)
    fractions = [f for _, f in calls]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(0.9)
    first_done = next(i for i, (label, _) in enumerate(calls) if "done" in label)
    assert any(0.0 < f for f in fractions[:first_done])  # reported while "a" ran
    with pytest.raises(ValueError, match="unique"):
        run_jobs(jobs[:1] * 2, workers=1)
    failing = Job("bad", paper_config(0.5).replace(
        reference="csv", reference_params={"path": "/nonexistent.csv"}))
    for workers in (1, 2):
        with pytest.raises(SimulationError, match="run bad failed"):
            run_jobs([jobs[1], failing], workers=workers)


def test_sweep_is_recorded(paper):
    _, metrics, _ = paper
    sweep = metrics["sweep"]
    assert sweep["samples"] == len(sweep["rows"]) == metrics["plan"]["sweep_samples"]
    assert isinstance(sweep["seed"], int)
    for row in sweep["rows"]:
        assert all(lo <= q <= hi for q, lo, hi in zip(row["q0"], sweep["q0_low"],
                                                       sweep["q0_high"]))
        assert row["e1"]["measured_s"] is not None


# --------------------------------------------------------------------------------------------
def test_e1_and_s_ec_settle_within_their_bounds(claims):
    e1 = claims["fig3.e1[Tec=1.5].exact_start"]
    s_ec = claims["fig3.s_ec[Tec=1.5].exact_start"]
    assert e1["pass"] and e1["measured_s"] < e1["bound_s"] == pytest.approx(3.0)
    assert s_ec["pass"] and s_ec["measured_s"] < s_ec["bound_s"]
    assert e1["premise"] == s_ec["premise"] == "assumes an exact estimate from the start"
    # under the cascade: counted from t0, the time the force estimate has entered its band
    for cascade, exact in ((claims["fig3.e1[Tec=1.5]"], e1),
                           (claims["fig3.s_ec[Tec=1.5]"], s_ec)):
        assert cascade["pass"] and cascade["premise"].startswith("cascade")
        first = cascade["segments"][0]
        assert first["t0_s"] == claims["fig2.force_error"]["segments"][0]["measured_s"] > 0
        assert cascade["measured_s"] == exact["measured_s"]
        assert cascade["bound_s"] == pytest.approx(first["bound_s"])
    assert e1["measured_s"] == pytest.approx(REFERENCE_E1["1/3"], abs=TIME_TOLERANCE)
    assert s_ec["measured_s"] == pytest.approx(REFERENCE_S_EC, abs=TIME_TOLERANCE)


def test_fast_setting_settles_within_one_second(claims):
    e1 = claims["fig3.e1[Tec=0.5].exact_start"]
    assert e1["pass"] and e1["measured_s"] < 1.0 == pytest.approx(e1["bound_s"])


def test_smaller_rho_converges_faster(claims):
    order = claims["fig4.ordering"]
    assert order["pass"]
    for label, measured in zip(order["labels"], order["measured_s"]):
        assert measured == pytest.approx(REFERENCE_E1[label], abs=TIME_TOLERANCE), label


def test_predefined_time_controller_is_much_slower_in_e1(claims):
    ratio = claims["fig5d.ratio"]
    assert ratio["pass"] and ratio["ratio"] >= ratio["factor"]
    assert claims["fig5d.faster"]["pass"]


def test_peak_torques_match_the_reference(paper):
    runs = {r["run"]: r for r in paper[1]["runs"]}
    for name, peak in REFERENCE_PEAK_TORQUE.items():
        assert runs[name]["peak_torque"] == pytest.approx(peak, rel=TORQUE_TOLERANCE), name


def test_force_estimate_converges_before_t_o2(claims):
    force = claims["fig2.force_error"]
    assert force["pass"] and force["measured_s"] < force["bound_s"]
    assert force["from_t0"]["bound_s"] == 1.0  # T_o2, the observer's own bound


def test_every_fail_carries_its_measured_cause(paper):
    out, metrics, _ = paper
    report = out.report.read_text()
    failed = [c for c in metrics["claims"] if c["pass"] is False]
    assert failed  # the quick reproduction has some (see the report)
    for c in failed:
        cause = c["cause"]
        assert cause["label"] and cause["lines"], c["id"]
        assert f"- `{c['id']}` (" in report and f"**Cause: {cause['label']}**" in report
        for line in cause["lines"]:
            assert f"  - {line}" in report
    # the from-t = 0 surface of a contact task: a contact begins after its bound (no re-run)
    late = next(c for c in failed if c["id"] == "panda_press_slide_release.s_ec.exact_start")
    assert late["cause"]["label"] == "premise" and not late["cause"]["ablations"]
    assert "a contact begins at" in late["cause"]["visible"][0]


# --------------------------------------------------------------------------------------------
def test_scalar_errors_reach_zero_within_tc():
    runs = run_scalar_test(0.6)
    for key, run in runs.items():
        settled = np.nonzero(np.abs(run.e) >= 1e-6)[0][-1] + 1
        assert run.t[settled] <= min(run.bound_s, T_C), key


def test_fig5_draws_a_run_whose_laws_declare_no_e1_bound(tmp_path):
    """Panel (c) spans twice the e1 bound; without one (the SMC of [13]) it spans the run."""
    run = simulate(SimulationConfig(controller="predefined_time", duration=1.0))
    assert bound_for(run, "e1")[0] is None
    path = fig5(run_scalar_test(1.0), run, run, tmp_path / "fig5.png")
    assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_base_rho_refuses_a_controller_without_rho_ec1():
    assert base_rho(SimulationConfig(controller_params={"rho_ec1": 0.2})) == 0.2
    with pytest.raises(ConfigError, match="arbitrary_time controller"):
        base_rho(SimulationConfig(controller="computed_torque"))


def test_first_entry_ignores_a_start_inside_the_band():
    t = np.arange(6.0)
    assert first_entry(t, np.array([0.0, 2.0, 2.0, 0.5, 2.0, 0.1]), 1.0) == 3.0
    assert first_entry(t, np.full(6, 2.0), 1.0) is None


def test_switch_windows_follow_contact_changes():
    t = np.arange(0.0, 0.1, 0.001)
    tau_ext = np.zeros((t.size, 2))
    tau_ext[50:, 1] = 1.0  # joint 2 engages at t = 0.05 s
    result = SimulationResult({"t": t, "tau_ext": tau_ext}, {})
    assert switch_times(result) == pytest.approx([0.05])
    mask = switch_mask(result, window=0.0105)
    assert not mask[:50].any() and mask[50:60].all() and not mask[61:].any()


def test_contact_switches_follow_the_contact_force():
    """With a recorded contact force, a joint torque J^T f crossing zero is not a switch."""
    t = np.arange(0.0, 0.1, 0.001)
    f_ext = np.zeros((t.size, 3))
    f_ext[30:70, 2] = 5.0  # touch at 0.03 s, lift off at 0.07 s
    tau_ext = np.zeros((t.size, 2))
    tau_ext[30:70, 0] = np.sin(np.arange(40))  # crosses zero while in contact
    result = SimulationResult({"t": t, "tau_ext": tau_ext, "f_ext": f_ext}, {})
    assert switch_times(result) == pytest.approx([0.03, 0.07])


def test_settling_after_the_touch_restarts_lemma_1_at_the_peak():
    from arbitrary_time.functions import settling_time_bound
    from arbitrary_time.paper.contact import settling_after_touch

    t = np.arange(0.0, 2.0, 0.001)
    f_ext = np.zeros((t.size, 3))
    f_ext[500:, 2] = 10.0  # touch at 0.5 s
    s_ec = np.zeros((t.size, 2))
    s_ec[500:560, 0] = np.linspace(0.0, 0.05, 60)  # grows until 59 ms after the touch ...
    s_ec[560:, 0] = 0.05 * np.exp(-20.0 * (t[560:] - t[559]))  # ... then decays
    e1 = np.zeros((t.size, 2))
    e1[500:800, 1] = 2e-3  # out of its 1e-3 band for 300 ms
    params = {"T_ec1": 1.5, "T_ec2": 1.5, "rho_ec2": 1 / 3}
    result = SimulationResult({"t": t, "tau_ext": np.zeros((t.size, 2)), "f_ext": f_ext,
                               "s_ec": s_ec, "e1": e1}, {"controller": {"params": params}})
    a = settling_after_touch(result)
    assert a["s_ec_peak"] == pytest.approx(0.05) and a["s_ec_peak_after_touch_s"] == \
        pytest.approx(0.059)
    assert a["s_ec_back_after_peak_s"] == pytest.approx(np.log(50.0) / 20.0, abs=1e-3)
    assert a["s_ec_bound_from_peak_s"] == settling_time_bound(0.05, 1.5, 1 / 3)
    assert a["e1_back_after_touch_s"] == pytest.approx(0.3) and a["e1_bound_s"] == 3.0
    assert settling_after_touch(SimulationResult({"t": t, "tau_ext": np.zeros((t.size, 2))},
                                                 {"controller": {"params": params}})) is None


@pytest.mark.parametrize("suffix, t_o2, step", [("", CONTACT_OBSERVER["T_o2"], "implicit"),
                                                 ("_paper_observer", 1.0, "explicit")])
def test_contact_tasks_are_judged(paper, claims, suffix, t_o2, step):
    """press_slide_release on panda and ur5, with the designed observer and with the paper's
    values: judged by the same claims as every run plus the force target and the torque
    limits; penetration stays within a few millimetres.
    """
    out, metrics, _ = paper
    report = out.report.read_text()
    for robot in ("panda", "ur5"):
        name = f"{robot}_press_slide_release{suffix}"
        label = f"`{name}` (T_o1 = {t_o2:g} s, T_o2 = {t_o2:g} s, {step} step of Eq. (8)): at"
        assert label in report and f"T_o2 is {t_o2:g} s" in report
        for what in ("e1", "e1.exact_start", "force_error", "s_ec", "s_ec.exact_start",
                     "contact_force", "torque", "force_recovery"):
            assert isinstance(claims[f"{name}.{what}"]["pass"], bool), what
        recovery = claims[f"{name}.force_recovery"]
        assert recovery["claim_type"] == "task" and recovery["requirement_s"] == 0.02
        assert claims[f"{name}.force_error"]["claim_type"] == "theorem"
        # the theorem's window after each switch is the observer's own: T_α + T_o2
        for seg in claims[f"{name}.force_error"]["segments"]:
            assert seg["bound_s"] == pytest.approx(seg["start_s"] + seg["gain_allowance_s"]
                                                   + t_o2)
            assert 0.0 <= seg["gain_allowance_s"] < np.pi / (2 * np.sqrt(470.0))
        row = next(r for r in metrics["contact"] if r["run"] == name)
        assert row["status"] == "completed"
        assert 0.0 < row["max_penetration_m"] < 5e-3
        assert len(row["switch_times_s"]) == 2  # touch and lift-off
        assert row["force_error_bound_s"] == t_o2
        after = row["after_touch"]
        assert after["s_ec_peak"] > 0.0 and after["s_ec_bound_from_peak_s"] > 0.0
    assert "Restarted at s_ec's peak after the touch" in report
    assert "fig_contact" in metrics["figures"]


@pytest.mark.parametrize("recovery, said", [(0.077, "inside"), (1.5, "outside"), (None, None)])
def test_contact_note_compares_the_recovery_with_t_o2(recovery, said):
    from arbitrary_time.paper.report import _within_bound

    note = _within_bound({"force_error_bound_s": 1.0, "force_error_recovery_s": [recovery]})
    if said is None:  # the error never came back: nothing to compare
        assert note == ""
    else:
        assert f"T_o2 is 1 s: the recovery is {said} it" in note
