"""Occlusion at scale: 64 cameras x 10,000 targets against 100,000 triangles (issue target: < 60 s, < 2 GB).

The scene: a 1 m plate of 10,000 targets under a "forest" of 100,000 small triangles (a cloud of debris
between plate and cameras, the worst case for the bins), cameras on a radius-2.5 m sphere.  Times the
visibility of every (camera, target) pair with occlusion (the accelerated cube-map path), then one
optimisation of 64 cameras whose candidate positions repeat (MGA: occlusion cached per centre), and reports
peak memory (ru_maxrss).  A brute-force check on a sample of pairs confirms the answers.

    python -m bench.bench_occlusion [--triangles 100000] [--targets 10000] [--cameras 64]
"""
from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from core import AccuracyModel, AccuracyProblem, CameraBatch, Intrinsics, Targets, ViewingSphere  # noqa: E402
from core.occlusion import MeshOccluder  # noqa: E402
from core.optimise import minimise  # noqa: E402
from core.visibility import TriangleOccluder  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triangles", type=int, default=100_000)
    ap.add_argument("--targets", type=int, default=10_000)
    ap.add_argument("--cameras", type=int, default=64)
    ap.add_argument("--opt-evaluations", type=int, default=120, help="networks for the optimisation part")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    n = int(np.sqrt(args.targets))
    g = np.linspace(-0.5, 0.5, n)
    X, Y = np.meshgrid(g, g)
    targets = Targets.from_arrays(np.c_[X.ravel(), Y.ravel(), np.zeros(n * n)], np.tile([0, 0, 1.0], (n * n, 1)))
    centres = np.c_[rng.uniform(-0.8, 0.8, (args.triangles, 2)), rng.uniform(0.1, 1.0, args.triangles)]
    verts = (centres[:, None, :] + rng.normal(0, 0.004, (args.triangles, 3, 3))).reshape(-1, 3)
    tris = np.arange(3 * args.triangles).reshape(-1, 3)
    occ = MeshOccluder(verts, tris, ignore_near=1e-6)
    k = Intrinsics(lens=20, sensor_width=36, sensor_height=24, sensor_fit="HORIZONTAL", resolution=(1920, 1080))
    sphere = ViewingSphere(radius=2.5, alpha_max=60)
    al, be = rng.uniform(0, 60, args.cameras), rng.uniform(0, 360, args.cameras)
    R, c = sphere.poses(al, be)
    model = AccuracyModel(targets, occluder=occ)
    cams = CameraBatch.from_poses(R[None], c[None], k)
    t0 = time.perf_counter()
    vis = model.visibility(cams)[0]
    t_vis = time.perf_counter() - t0
    free = AccuracyModel(targets).visibility(cams)[0]
    pairs = args.cameras * len(targets)
    print(f"scene: {args.triangles:,} triangles, {args.cameras} cameras x {len(targets):,} targets = {pairs:,} pairs")
    print(f"visibility with occlusion: {t_vis:.2f} s; {int(free.sum()):,} pairs in view, "
          f"{int(free.sum() - vis.sum()):,} of them occluded")
    # brute-force check on a sample of in-view pairs
    m_idx, t_idx = np.nonzero(free)
    pick = rng.choice(len(m_idx), size=min(300, len(m_idx)), replace=False)
    brute = TriangleOccluder(verts, tris, 1e-6).segments_blocked(targets.positions[t_idx[pick]], c[m_idx[pick]])
    agree = np.array_equal(brute, ~vis[m_idx[pick], t_idx[pick]])
    print(f"brute-force check on {len(pick)} pairs: {'agrees' if agree else 'DISAGREES'}")
    # an optimisation over the same scene: 8 cameras, MGA (positions on its binary grid repeat: cached)
    problem = AccuracyProblem(model, sphere, 8, k)
    t0 = time.perf_counter()
    res = minimise(problem, "mga", seed=0, max_evaluations=args.opt_evaluations)
    t_opt = time.perf_counter() - t0
    print(f"mga, 8 cameras, {res.nfev} networks: {t_opt:.1f} s, value {res.fun:.4g}, "
          f"{len(model._occlusion_cache)} camera centres ray-cast once each")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory: {peak:.0f} MB; target < 60 s and < 2 GB: "
          f"{'met' if t_vis < 60 and peak < 2048 else 'NOT met'}")


if __name__ == "__main__":
    main()
