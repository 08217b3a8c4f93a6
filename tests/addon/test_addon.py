"""The add-on's checks (tests/addon/checks.py) with the bpy 5.0 wheel; the same checks run inside Blender 3.4
in test_blender_binary.py."""
import pytest

from . import checks


@pytest.mark.parametrize("check", checks.CHECKS, ids=[c.__name__[len("check_"):] for c in checks.CHECKS])
def test_addon(addon, check):
    check(addon)


def test_figures(addon, capsys):
    """Prints what the checks measured (run with -s): drawing time of 1,024 ellipsoids and the like."""
    if "evaluate_1024_seconds" not in addon.figures:
        checks.check_thousand_ellipsoids(addon)
    with capsys.disabled():
        print("\ncamnet add-on figures (bpy wheel):", {k: float(f"{v:.4g}") if isinstance(v, float) else v
                                                     for k, v in sorted(addon.figures.items())})
