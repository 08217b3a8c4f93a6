import json
from pathlib import Path

import pytest

from batch.cli import main

ROOT = Path(__file__).resolve().parents[1]
ROOM = {"method": "stereo", "problem": "heterogeneous",
        "room": {"bounds": [[0, 4], [0, 2.5], [1.0, 2.2]]},
        "volume": {"vertices": [[1, 0.75], [3, 0.75], [3, 1.75], [1, 1.75]], "step": 0.2, "dims": 2, "height": 1.0},
        "pivots": [{"position": [1.5, 1.25], "radii": [0.25], "requirements": [400, 150]}],
        "rig": {"baseline": 0.12, "focal_px": 500, "resolution": [640, 480], "depth_min": 0.5, "depth_max": 4.0},
        "count": 4, "optimiser": {"name": "default", "seed": 0, "max_evaluations": 3000}, "refine_evaluations": 300}


def _job(tmp_path, **change):
    job = json.loads(json.dumps(ROOM))
    job.update(change)
    p = tmp_path / "job.json"
    p.write_text(json.dumps(job))
    return p


def test_stereo_optimise_and_evaluate_agree(tmp_path):
    out = tmp_path / "o"
    assert main(["optimise", str(_job(tmp_path)), "--out", str(out), "--quiet"]) == 0
    rep = json.loads((out / "report.json").read_text())
    s = rep["stereo"]
    assert len(s["rigs"]) == 4 and {"objective", "slacks", "average_resolution", "pivot_resolution",
                                    "average_error_3d"} <= set(s)
    for name in ("resolution_map.png", "profiles.png", "convergence.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    # judge the same rigs with evaluate: same objective
    rigs = [{"centre": r["centre"], "yaw": r["yaw"], "pitch": r["pitch"]} for r in s["rigs"]]
    assert main(["evaluate", str(_job(tmp_path, rigs=rigs)), "--out", str(tmp_path / "e"), "--quiet"]) == 0
    ev = json.loads((tmp_path / "e" / "report.json").read_text())["stereo"]
    assert ev["objective"] == pytest.approx(s["objective"], rel=1e-9)


def test_stereo_baseline_runs(tmp_path):
    assert main(["optimise", str(_job(tmp_path, problem="baseline")), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    rep = json.loads((tmp_path / "b" / "report.json").read_text())
    assert rep["problem"] == "baseline" and len(rep["stereo"]["rigs"]) == 4
    assert all(abs(r["centre"][2] - 2.2) < 1e-9 for r in rep["stereo"]["rigs"])  # on the walls at z_max


@pytest.mark.parametrize("change,words", [
    ({"pivots": [{"position": [9, 9], "radii": [0.25], "requirements": [400, 150]}]}, "pivot"),
    ({"pivots": [{"position": [1.5, 1.25], "radii": [0.5, 0.25], "requirements": [400, 300, 150]}]}, "radii"),
    ({"pivots": [{"position": [1.5, 1.25], "radii": [0.25], "requirements": [100, 150]}]}, "requirement"),
    ({"rig": {"baseline": 0.12, "depth_min": 4.0, "depth_max": 1.0}}, "D"),
    ({"rig": {"baseline": 0.0}}, "baseline"),
    ({"volume": {"vertices": [[1, 1], [2, 2], [3, 3]], "step": 0.2}}, "vertices"),
    ({"problem": "magic"}, "problem")])
def test_stereo_bad_input(tmp_path, capsys, change, words):
    assert main(["optimise", str(_job(tmp_path, **change)), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert not (tmp_path / "o").exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words.lower() in err[0].lower(), err
