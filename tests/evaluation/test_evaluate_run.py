"""evaluate_run on folders written in the test, and the `pipeslam eval` command."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from eval_fixtures import make_truth, report_from_truth, subsample, truth_document

from pipeslam.cli.app import main
from pipeslam.errors import InputError
from pipeslam.evaluation import evaluate_run
from pipeslam.evaluation.summary import summary_rows
from pipeslam.types import Trajectory


@pytest.fixture
def folders(write_truth: Callable[..., Path], write_run: Callable[..., Path]) -> tuple[Path, Path]:
    """A truth folder and a run that reproduces it at 10 Hz with 1 cm / 1 mrad covariances."""
    truth = make_truth()
    doc = truth_document(truth.distance_m)
    est = subsample(truth, 10)
    cov = np.tile(np.diag([1e-6] * 3 + [1e-4] * 3), (len(est), 1, 1))
    est = Trajectory(t_ns=est.t_ns, T_map_base=est.T_map_base, covariance=cov)
    return write_run(est, report_from_truth(doc)), write_truth(truth, doc)


def test_truth_against_itself_scores_perfectly(folders: tuple[Path, Path]) -> None:
    run, truth = folders
    res = evaluate_run(run, truth)
    traj = res["trajectory"]
    # TUM files keep 1 µm and 1e-9 quaternions: that is all the error left
    assert traj["ape_unaligned"]["rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert traj["ape_aligned"]["rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert traj["rpe"]["rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert res["diameter"]["error_m"] == pytest.approx(0.0, abs=1e-15)
    assert res["anomalies"]["f1"] == 1.0
    assert res["consistency"]["unaligned"]["mean_nees"] == pytest.approx(0.0, abs=1e-3)
    assert any("'end' kept out of recall" in n for n in res["notes"])


def test_missing_covariance_gives_null_consistency_with_a_note(folders: tuple[Path, Path]) -> None:
    run, truth = folders
    (run / "covariance.npz").unlink()
    res = evaluate_run(run, truth)
    assert res["consistency"] is None
    assert any("covariance.npz not found" in n for n in res["notes"])


def test_report_without_diameter_or_anomalies_scores_the_rest(
    folders: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run, truth = folders
    report = json.loads((run / "report.json").read_text())
    del report["diameter"], report["anomalies"]
    (run / "report.json").write_text(json.dumps(report))
    res = evaluate_run(run, truth)
    assert res["diameter"] is None and res["anomalies"] is None
    assert res["trajectory"]["ape_unaligned"]["rmse_m"] == pytest.approx(0.0, abs=1e-6)
    assert any("has no 'diameter.value_m'" in n for n in res["notes"])
    assert any("has no 'anomalies'" in n for n in res["notes"])
    assert main(["eval", str(run), "--truth", str(truth)]) == 0
    assert "n/a (not in report.json)" in capsys.readouterr().out


def test_bad_inputs_name_the_file(folders: tuple[Path, Path]) -> None:
    run, truth = folders
    np.savez(run / "covariance.npz", t=np.zeros(3), cov=np.zeros((3, 3, 3)))
    with pytest.raises(InputError, match=r"covariance\.npz: expected t \(N,\) and cov \(N, 6, 6\)"):
        evaluate_run(run, truth)
    est = subsample(make_truth(), 10)
    np.savez(run / "covariance.npz", t=est.t_ns * 1e-9, cov=np.zeros((len(est), 6, 6)))
    with pytest.raises(InputError, match=r"covariance\.npz: covariance of pose 0 is not positive definite"):
        evaluate_run(run, truth)
    np.savez(run / "covariance.npz", t=np.array([5.0]), cov=np.eye(6)[None])
    with pytest.raises(InputError, match=r"covariance\.npz: t\[0\] = 5\.000000 s has no pose"):
        evaluate_run(run, truth)
    (run / "covariance.npz").unlink()
    report = json.loads((run / "report.json").read_text())
    report["diameter"] = {"value_m": "0.3"}
    (run / "report.json").write_text(json.dumps(report))
    with pytest.raises(InputError, match=r"report\.json: key 'diameter\.value_m' is not a number"):
        evaluate_run(run, truth)
    report["diameter"] = [0.3]
    (run / "report.json").write_text(json.dumps(report))
    with pytest.raises(InputError, match=r"report\.json: key 'diameter' missing or not an object"):
        evaluate_run(run, truth)
    doc = json.loads((truth / "truth.json").read_text())
    doc["pieces"][0].pop("end_m")
    (truth / "truth.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"truth\.json: pieces\[0\] needs numbers start_m, end_m, diameter_m"):
        evaluate_run(run, truth)


def test_cli_writes_eval_json_and_prints_a_table(
    folders: tuple[Path, Path], capsys: pytest.CaptureFixture[str]
) -> None:
    run, truth = folders
    assert main(["eval", str(run), "--truth", str(truth)]) == 0
    written = json.loads((run / "eval.json").read_text())
    assert written["anomalies"]["f1"] == 1.0
    assert written["trajectory"]["matched_poses"] == 101
    out = capsys.readouterr().out
    assert "APE unaligned rmse" in out and "anomalies P / R / F1" in out


def test_cli_out_option_and_tolerance(folders: tuple[Path, Path], tmp_path: Path) -> None:
    run, truth = folders
    target = tmp_path / "scores" / "e.json"
    assert main(["eval", str(run), "--truth", str(truth), "--out", str(target),
                 "--anomaly-tolerance", "0.2"]) == 0
    assert json.loads(target.read_text())["anomalies"]["tolerance_m"] == 0.2
    assert not (run / "eval.json").exists()


def test_cli_missing_truth_exits_2_with_one_line(
    folders: tuple[Path, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run, _ = folders
    missing = tmp_path / "nowhere"
    assert main(["eval", str(run), "--truth", str(missing)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pipeslam: error: {missing / 'truth.tum'}: file not found"]


def test_a_profile_with_sigma_is_scored_and_summarised(folders: tuple[Path, Path]) -> None:
    """profile.csv's clean slices (on the straight pieces, away from every anomaly) against
    the truth's 300 mm: 0.05 mm off with σ 0.05 mm is z = 1 everywhere."""
    run, truth = folders
    s = np.arange(0.05, 2.0, 0.1)
    lines = ["chainage_m,diameter_m,diameter_sigma_m,ovality,in_bend"]
    lines += [f"{x:.2f},{0.30005:.6f},{5e-5:.6f},0.0,{int(1.0 <= x < 1.4)}" for x in s]
    (run / "profile.csv").write_text("\n".join(lines) + "\n")
    res = evaluate_run(run, truth)
    prof = res["profile"]
    # 20 slices: 4 in the bend; within 15 cm plus half its length of an anomaly (the dent
    # 0.35-0.65, the joint 0.75-0.95, the bend's 0.85-1.55, the deposit 1.45-1.95, the end): 13
    assert prof["slices"] == 3
    assert prof["rms_z"] == pytest.approx(1.0, abs=1e-6) and prof["within_2sigma"] == 1.0
    assert prof["error_mean_m"] == pytest.approx(5e-5, abs=1e-9)
    rows = dict(summary_rows(res))
    assert rows["profile slices within ±2σ"] == "100% of 3 (rms z 1.00)"
