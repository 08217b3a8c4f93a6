import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from core import AccuracyModel, AccuracyProblem, CameraBatch, InputError, Targets
from core.camera import look_at_rotation
from core.optimise import minimise
from core.placement import BoxRegion, RailRegion, SurfaceRegion, free_rotation

from .conftest import WORKED_INTRINSICS, grid_targets

ROOT = Path(__file__).resolve().parents[1]


def test_rail_and_surface_parameterisations():
    rail = RailRegion([[0, 0, 0], [2, 0, 0], [2, 1, 0]])          # length 3
    np.testing.assert_allclose(rail.param_positions(np.array([[0.0], [1 / 3], [0.5], [1.0]])),
                               [[0, 0, 0], [1, 0, 0], [1.5, 0, 0], [2, 1, 0]])
    # a 2 x 1 rectangle as two triangles: uniform (u, v) lands uniformly on it
    surf = SurfaceRegion([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    p = surf.param_positions(np.random.default_rng(0).random((20000, 2)))
    assert (p[:, 0] >= -1e-12).all() and (p[:, 0] <= 2 + 1e-12).all() and (p[:, 1] <= 1 + 1e-12).all()
    np.testing.assert_allclose(p.mean(axis=0), [1.0, 0.5, 0.0], atol=0.02)
    assert abs(np.mean(p[:, 0] < 1.0) - 0.5) < 0.02                # half the area left of x = 1
    with pytest.raises(InputError, match="empty"):
        BoxRegion((0, 0, 1), (1, 1, 0))
    with pytest.raises(InputError, match="two points"):
        RailRegion([[0, 0, 0]])


def test_free_rotation_matches_look_at():
    c = np.array([1.5, -2.0, 1.2])
    d = -c / np.linalg.norm(c)                                     # looking at the origin
    yaw = np.degrees(np.arctan2(d[1], d[0]))
    pitch = np.degrees(np.arcsin(d[2]))
    R = free_rotation(yaw, pitch, 0.0)
    np.testing.assert_allclose(R, look_at_rotation(c, np.zeros(3)), atol=1e-12)
    Rr = free_rotation(yaw, pitch, 30.0)
    np.testing.assert_allclose(Rr @ Rr.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(Rr[2], R[2], atol=1e-12)           # roll keeps the optical axis
    assert np.degrees(np.arccos(np.clip(Rr[0] @ R[0], -1, 1))) == pytest.approx(30.0)


def test_box_region_optimisation_keeps_cameras_inside():
    targets = grid_targets()
    box = BoxRegion((-2.0, -2.0, 1.5), (2.0, 2.0, 2.5))
    problem = AccuracyProblem(AccuracyModel(targets), box, 4, WORKED_INTRINSICS)
    problem.check_reachable()
    res = minimise(problem, "default", seed=0, max_evaluations=3000)
    assert res.unobservable == 0
    _, c = problem.network(res.x)
    assert (c >= np.array(box.lo) - 1e-9).all() and (c <= np.array(box.hi) + 1e-9).all()
    free = AccuracyProblem(AccuracyModel(targets), box, 4, WORKED_INTRINSICS, free_orientation=True)
    assert free.dim == 24 and free.periodic.reshape(4, 6)[0].tolist() == [False, False, False, True, False, True]


def test_depth_of_field_limits_visibility():
    targets = Targets.from_arrays([[0, 0, 0], [0, 0, -3.0]], [[0, 0, 1], [0, 0, 1]])
    R = look_at_rotation(np.array([[0.0, 0.1, 2.0]]), np.zeros(3))
    c = np.array([[0.0, 0.1, 2.0]])
    cams = CameraBatch.from_poses(R[None], c[None], WORKED_INTRINSICS)
    assert AccuracyModel(targets).visibility(cams)[0, 0].tolist() == [True, True]
    assert AccuracyModel(targets, depth_range=(0.5, 3.0)).visibility(cams)[0, 0].tolist() == [True, False]
    with pytest.raises(InputError, match="depth_range"):
        AccuracyModel(targets, depth_range=(2.0, 1.0))


def test_batch_jobs_with_regions(tmp_path):
    from batch.cli import main

    d = tmp_path / "job"
    shutil.copytree(ROOT / "examples" / "plane4", d)
    job = json.loads((d / "optimise.json").read_text())
    del job["sphere"]
    job["optimiser"] = {"name": "default", "seed": 0, "max_evaluations": 1500}
    # a ceiling rail (a square loop 2 m up) and a wall-mounted surface
    job["region"] = {"rail": [[-1.5, -1.5, 2], [1.5, -1.5, 2], [1.5, 1.5, 2], [-1.5, 1.5, 2], [-1.5, -1.5, 2]]}
    (d / "rail.json").write_text(json.dumps(job))
    assert main(["optimise", str(d / "rail.json"), "--out", str(tmp_path / "rail"), "--quiet"]) == 0
    rep = json.loads((tmp_path / "rail" / "report.json").read_text())
    assert rep["search_space"]["kind"] == "rail" and all(abs(c["location"][2] - 2) < 1e-9 for c in rep["cameras"])
    (d / "ceiling.obj").write_text("v -2 -2 2.2\nv 2 -2 2.2\nv 2 2 2.2\nv -2 2 2.2\nf 1 2 3 4\n")
    job["region"] = {"surface": {"mesh": "ceiling.obj"}}
    job["orientation"] = "free"
    (d / "free.json").write_text(json.dumps(job))
    assert main(["optimise", str(d / "free.json"), "--out", str(tmp_path / "free"), "--quiet"]) == 0
    rep = json.loads((tmp_path / "free" / "report.json").read_text())
    assert rep["search_space"]["orientation"] == "free" and len(rep["cameras"][0]["params"]) == 5
    job["sphere"] = {"radius": 2}
    (d / "both.json").write_text(json.dumps(job))
    assert main(["optimise", str(d / "both.json"), "--out", str(tmp_path / "both"), "--quiet"]) == 2


def test_standoff_limits_visibility():
    targets = Targets.from_arrays([[0, 0, 0], [0.3, 0, 0]], [[0, 0, 1], [0, 0, 1]])
    c = np.array([[0.0, 0.0, 2.0]])
    R = look_at_rotation(c, np.zeros(3))
    cams = CameraBatch.from_poses(R[None], c[None], WORKED_INTRINSICS)
    # distances 2.0 and √(4 + 0.09) = 2.022: a stand-off of at most 2.01 m keeps only the first
    assert AccuracyModel(targets, standoff_range=(0.5, 2.01)).visibility(cams)[0, 0].tolist() == [True, False]
    assert AccuracyModel(targets, standoff_range=(2.01, 3.0)).visibility(cams)[0, 0].tolist() == [False, True]
    with pytest.raises(InputError, match="standoff"):
        AccuracyModel(targets, standoff_range=(3.0, 1.0))
