"""Batch mode inside a real Blender, on the open scene::

    blender -b SCENE.blend --python batch/run.py -- optimise|evaluate JOB.json --out DIR [--quiet] [--seed N]

Jobs may name the scene's objects (``"targets": {"objects": ["Plate"], "source": {"vertex_group": "targets"}}``,
``"template_camera": "Camera"``, ``"cameras": {"collection": "Rig"}``); DIR also gets ``result.blend`` with the
cameras and ellipsoids drawn as the add-on draws them.  Exit status 0 / 2 (user mistake) / 1 (internal error),
as ``python -m batch``.
"""
import os
import sys
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as python -m batch (see batch/__main__.py); numpy may be loaded already

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # Blender runs this file as a script


def _main() -> int:
    from batch.blender_scene import load_addon

    load_addon()  # before anything imports core: batch must use the add-on's core
    from batch import cli

    return cli.main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else [], in_blender=True)


try:
    code = _main()
except SystemExit:
    raise
except BaseException:  # an internal error: Blender itself would exit 0 after printing it
    import traceback

    traceback.print_exc()
    code = 1
sys.exit(code)
