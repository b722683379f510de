"""The friction study (bench/slip_study.py, docs/slip.md), its config file and the slip text.

A shortened study: seconds of sim time, one mu. The checks: a coulomb run at mu = 0.3 slides
and one at mu = 1e6 does not (and then equals the exact run bit for bit); a diverging run is a
row, not a crash; the window and claim arithmetic by hand; the shipped claims config loads,
differs from the defaults in exactly its two keys and reproduces the three claims of
docs/robustness.md; the one-line text of snake-experiment and snake-report names the slip of a
coulomb run and nothing of it in the exact mode.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from snake_study import experiment, report
from snake_study.metrics import run_summary, slip_text, steps_over_f_max_text
from snake_study.run import run_experiment
from snake_study.scenario import ExperimentSetup, load_experiment_setup, setup_from_mapping

ROOT = Path(__file__).resolve().parents[1]
STUDY = ROOT / "bench" / "slip_study.py"
CLAIMS_FILE = ROOT / "config" / "experiments" / "section4_paper_claims.yaml"


@pytest.fixture(scope="module")
def study():
    """bench/slip_study.py; its pure core and tables (slip_study_core, slip_study_tables) are
    reachable as ``study.core`` and ``study.tables``."""
    path = list(sys.path)
    spec = importlib.util.spec_from_file_location("slip_study", STUDY)
    module = importlib.util.module_from_spec(spec)
    sys.modules["slip_study"] = module
    try:
        spec.loader.exec_module(module)
        module.core = sys.modules["slip_study_core"]
        module.tables = sys.modules["slip_study_tables"]
        yield module
    finally:
        for name in ("slip_study", "slip_study_core", "slip_study_tables"):
            sys.modules.pop(name, None)
        sys.path[:] = path


@pytest.fixture(scope="module")
def claims_doc():
    return yaml.safe_load(CLAIMS_FILE.read_text())


def test_low_friction_slides_huge_friction_is_the_exact_mode(study, claims_doc):
    d = 3.0
    ice = study.one_run("defaults", "proposed", 0.3, 1.0, claims_doc, d)
    grip = study.one_run("defaults", "proposed", 1e6, 1.0, claims_doc, d)
    exact = study.one_run("defaults", "proposed", None, 1.0, claims_doc, d)
    assert ice["status"] == grip["status"] == exact["status"] == "ok"
    # mu m g = 2.0 N per wheel: the start of the proposed controller needs more, wheels skid
    assert ice["sliding_fraction"] > 0.05 and ice["slip_distance_m"] > 0.1
    assert 0.0 <= ice["first_slide_s"] < 0.5 and ice["max_lateral_speed_mps"] > 0.1
    assert ice["saturated_fraction"] > 0.0  # the torque limit acts while they do
    # mu = 1e6: no wheel slides and every step is the exact RK4 step
    assert grip["sliding_fraction"] == 0.0 and grip["slip_distance_m"] == 0.0
    assert grip["lock_in_s"] == 0.0 and grip["first_slide_s"] is None
    assert exact["sliding_fraction"] is None and exact["contact"] == "exact"
    for key in ("distance_x_m", "late.winding_m", "late.mean_torque_Nm",
                "late.mean_side_force_stuck_N", "max_abs_torque_Nm"):
        assert grip[key] == exact[key], key
    # and the skid changes the run
    assert ice["distance_x_m"] != exact["distance_x_m"]


def test_a_diverging_run_is_a_row_with_the_time_it_reached(study, claims_doc):
    # without a torque limit the controller answers sliding wheels with ever larger torques
    row = study.one_run("defaults", "ordinary", 0.3, None, claims_doc, 0.5)
    assert row["status"] == "diverged" and 0.0 <= row["reached_s"] < 0.5
    assert "non-finite" in row["error"]
    assert study.core.claims_table([row]) == []


def test_point_documents(study, claims_doc):
    doc = study.core.point_document("claims", claims_doc, mu=0.5, tau_max_Nm=1.0, dt_s=5e-4)
    setup = setup_from_mapping(doc)
    assert setup.controller.alpha_m_frame == "world"
    assert setup.sim.initial.serpenoid_a_rad == 0.1
    assert setup.sim.contact.model == "coulomb" and setup.sim.contact.mu == 0.5
    assert setup.controller.tau_max_Nm == 1.0 and setup.sim.dt_s == 5e-4
    plain = setup_from_mapping(study.core.point_document("defaults", claims_doc, mu=None,
                                                    tau_max_Nm=None))
    assert plain.sim == ExperimentSetup().sim and plain.controller == ExperimentSetup().controller
    assert claims_doc == yaml.safe_load(CLAIMS_FILE.read_text())  # not changed by the merge
    with pytest.raises(ValueError, match="mu must be a finite number > 0, got -1"):
        study.core.point_document("defaults", claims_doc, mu=-1.0, tau_max_Nm=None)
    with pytest.raises(ValueError, match="point must be one of"):
        study.core.point_document("elsewhere", claims_doc, mu=None, tau_max_Nm=None)


def test_window_metrics_by_hand(study):
    t = np.array([0.0, 1.0, 2.0, 3.0])
    r = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [6.0, 0.0]])
    c = np.array([0.0, 0.5, -0.25, 0.1])
    tau = np.array([[3.0, 4.0], [0.0, 1.0], [0.0, 2.0], [0.0, 3.0]])
    f = np.array([[1.0, 0.0], [0.0, 2.0], [10.0, 0.0], [0.0, 4.0]])
    sliding = np.array([[False, False], [False, False], [True, False], [False, False]])
    v = np.array([[0.0, 0.0], [0.0, 0.0], [0.5, 0.0], [0.0, 0.0]])
    w = study.core.window_metrics(t, r, c, tau, f, sliding, v, (1.0, 3.0), weight_N=2.0)
    assert w["mu_needed_max"] == 2.0  # max |f_i| = 4 N on the stuck rows, m g = 2 N
    assert w["rows"] == 3 and w["stuck_rows"] == 2
    assert w["sliding_fraction"] == 1 / 6
    assert w["slip_distance_m"] == 0.5  # 0.5 m/s over the 1 s after t = 2
    assert w["winding_m"] == 0.75 and w["distance_x_m"] == 5.0
    assert w["mean_side_force_stuck_N"] == 3.0  # (2 + 4) / 2: the sliding row is left out
    assert w["mean_torque_Nm"] == 2.0
    exact = study.core.window_metrics(t, r, c, tau, f, None, None, (0.0, 3.0))
    assert exact["sliding_fraction"] == 0.0 and exact["mean_side_force_stuck_N"] == 4.25
    with pytest.raises(ValueError, match="no row in the window"):
        study.core.window_metrics(t, r, c, tau, f, None, None, (5.0, 6.0))


def test_claims_arithmetic(study):
    p = {"late.winding_m": 0.6, "late.mean_side_force_stuck_N": 0.5, "late.mean_torque_Nm": 0.06}
    o = {"late.winding_m": 0.05, "late.mean_side_force_stuck_N": 2.0,
         "late.mean_torque_Nm": 0.1}
    c = study.core.claims(p, o, "late")
    assert c["W_p/W_o"] == pytest.approx(12.0) and c["F_o/F_p"] == 4.0
    assert c["T_p/T_o"] == pytest.approx(0.6) and c["holds.all"]
    c = study.core.claims({**p, "late.mean_torque_Nm": 0.04}, o, "late")
    assert c["holds.winding"] and c["holds.side_force"] and not c["holds.torque"]
    assert not c["holds.all"]
    c = study.core.claims({**p, "late.mean_side_force_stuck_N": None}, o, "late")
    assert c["F_o/F_p"] is None and not c["holds.side_force"]


def test_the_claims_config_is_the_point_of_robustness_md(study, claims_doc):
    setup = load_experiment_setup(CLAIMS_FILE)
    base = ExperimentSetup()
    want_sim = dataclasses.replace(
        base.sim, initial=dataclasses.replace(base.sim.initial, serpenoid_a_rad=0.1))
    assert setup.sim == want_sim  # exact contact, shipped step, near-straight start
    assert setup.controller == dataclasses.replace(base.controller, alpha_m_frame="world")
    assert setup.params == base.params
    # the three claims over 15-30 s (docs/robustness.md: 11.0, 3.35, 0.62 at this point)
    rows = [study.one_run("claims", k, None, None, claims_doc, 30.0) for k in study.core.KINDS]
    (late,) = [c for c in study.core.claims_table(rows) if c["window"] == "late"]
    assert late["W_p/W_o"] == pytest.approx(11.0, abs=0.05)
    assert late["F_o/F_p"] == pytest.approx(3.35, abs=0.005)
    assert late["T_p/T_o"] == pytest.approx(0.62, abs=0.005)
    assert late["holds.all"]


def test_the_slip_config_is_a_cell_of_the_study(study, claims_doc):
    shipped = load_experiment_setup(CLAIMS_FILE.with_name("section4_paper_claims_slip.yaml"))
    cell = setup_from_mapping(study.core.point_document("claims", claims_doc, mu=0.3,
                                                   tau_max_Nm=study.core.TAU_MAX_NM))
    assert shipped.sim == cell.sim and shipped.controller == cell.controller
    assert shipped.params == cell.params


def test_the_claims_config_runs_in_one_command(tmp_path, capsys):
    assert experiment.main(["--compare", "--duration", "0.5", "--no-figures", "--quiet",
                            "--config", str(CLAIMS_FILE), "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert out.count("|f| > f_max in 0 physics steps") == 2  # steps over the side-force bound
    # exact contact: nothing slides (the part before the output folder)
    assert not any("slid" in li.split(" -> ")[0] or "slip" in li.split(" -> ")[0]
                   for li in out.splitlines())


def test_slip_text_of_a_summary():
    assert slip_text({"sliding_fraction": None, "slip_distance_m": None,
                      "lock_in_s": None}) == ""
    text = slip_text({"sliding_fraction": 0.0231, "slip_distance_m": [0.1, 0.3, 0.012],
                      "lock_in_s": 1.234})
    assert text == (", wheels sliding 2.31 % of wheel-steps, slide distance 0.412 m (all "
                    "wheels, most 0.300 m on wheel 2), lock-in at 1.23 s")
    assert slip_text({"sliding_fraction": 0.5, "slip_distance_m": [1.0],
                      "lock_in_s": None}).endswith(", never locked in")


def test_steps_over_f_max_text_names_the_bound():
    assert steps_over_f_max_text({"slip_steps": 0}) == "|f| > f_max in 0 physics steps"
    assert steps_over_f_max_text({"slip_steps": 1}) == "|f| > f_max in 1 physics step"
    assert steps_over_f_max_text({"slip_steps": None}) == "|f| > f_max: -"


def _coulomb_config(tmp_path, mu):
    path = tmp_path / f"mu{mu}.yaml"
    path.write_text(f"sim:\n  contact:\n    model: coulomb\n    mu: {mu}\n"
                    "controller:\n  tau_max_Nm: 1.0\n")
    return path


def test_experiment_line_names_the_slip_of_a_coulomb_run(tmp_path, capsys):
    cfg = _coulomb_config(tmp_path, 0.3)
    assert experiment.main(["--controller", "ordinary", "--duration", "1", "--no-figures",
                            "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out
    s = run_summary(run_experiment("ordinary", load_experiment_setup(cfg), 1.0))
    assert s["sliding_fraction"] > 0.0
    assert f"wheels sliding {100 * s['sliding_fraction']:.2f} % of wheel-steps" in line
    assert f"slide distance {sum(s['slip_distance_m']):.3f} m" in line
    # the steps over the side-force bound and the sliding wheels: two words, one each
    assert f"|f| > f_max in {s['slip_steps']} physics step" in line
    assert "slip" not in line.split(" -> ")[0], line
    assert ("never locked in" if s["lock_in_s"] is None else "lock-in at") in line


def test_report_line_names_the_slip_of_a_coulomb_run(tmp_path, capsys, monkeypatch):
    record = run_experiment("ordinary", load_experiment_setup(_coulomb_config(tmp_path, 0.3)),
                            1.0)
    exact = run_experiment("ordinary", ExperimentSetup(), 1.0)
    for rec, slips in ((record, True), (exact, False)):
        monkeypatch.setattr(report, "load_run", lambda *a, rec=rec, **k: rec)
        assert report.main([str(tmp_path / "bag"), "--no-figures",
                            "--out", str(tmp_path / "rep")]) == 0
        line = capsys.readouterr().out
        assert ("% of wheel-steps" in line) is slips and ("lock-in" in line
                                                         or "never locked in" in line) is slips
        assert "winding" in line


def test_a_diverging_coulomb_run_without_torque_limit_names_the_fix(tmp_path, capsys):
    cfg = tmp_path / "nolimit.yaml"
    cfg.write_text("sim:\n  contact:\n    model: coulomb\n    mu: 0.3\n")
    assert experiment.main(["--controller", "ordinary", "--duration", "0.5", "--no-figures",
                            "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "the simulation failed" in err and "set controller.tau_max_Nm" in err


def test_start_phases_stay_below_the_mirror_phase(study, claims_doc):
    import math

    assert study.core.start_phases(4) == [0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4]
    with pytest.raises(ValueError, match="start phases must be >= 1, got 0"):
        study.core.start_phases(0)
    # the phase pi mirrors the start (phi -> -phi), and a mirrored start slides the same
    a = study.one_run("defaults", "ordinary", 0.3, 1.0, claims_doc, 1.0, phase_rad=0.0)
    b = study.one_run("defaults", "ordinary", 0.3, 1.0, claims_doc, 1.0, phase_rad=math.pi)
    c = study.one_run("defaults", "ordinary", 0.3, 1.0, claims_doc, 1.0,
                      phase_rad=math.pi / 2)
    assert b["sliding_fraction"] == pytest.approx(a["sliding_fraction"], abs=1e-3)
    assert b["distance_x_m"] == pytest.approx(a["distance_x_m"], abs=1e-6)
    assert c["distance_x_m"] != pytest.approx(a["distance_x_m"], abs=1e-3)
