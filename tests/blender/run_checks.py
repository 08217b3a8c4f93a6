"""Run the add-on's checks (tests/addon/checks.py) inside a real Blender, the add-on installed from the zip.

    blender -b --factory-startup --python-exit-code 1 --python tests/blender/run_checks.py -- \
        --zip camnet-0.1.0.zip --out report.json [--install legacy|extension] [--block-scipy] [--scipy-from-extension]

also runs with the bpy wheel's Python (``python tests/blender/run_checks.py -- ...``).  Point Blender's user
folders at a temporary directory first (BLENDER_USER_SCRIPTS / _CONFIG / _RESOURCES / _EXTENSIONS): the zip
is installed there exactly as Preferences > Add-ons > Install from Disk does.

* ``--install legacy`` (default): ``preferences.addon_install`` + enable "camnet" (Blender 3.4+, bl_info);
* ``--install extension``: ``extensions.package_install_files`` into the user_default repository
  (Blender 4.2+, blender_manifest.toml, the scipy wheel installed by Blender);
* ``--block-scipy``: scipy cannot be imported (as on a Blender without it): runs the no-scipy checks;
* ``--scipy-from-extension``: scipy may only come from the extensions' own site-packages (proves the bundled
  wheel is what the add-on uses).

Writes ``--out`` (JSON: versions, one entry per check with passed / error / numbers) and exits 1 when a check
failed.  Test-only code: it may touch sys.meta_path; the add-on never does.
"""
import argparse
import importlib.machinery
import importlib.util
import json
import os
import sys
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
CHECKS_FILE = os.path.join(os.path.dirname(HERE), "addon", "checks.py")


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="run_checks.py")
    p.add_argument("--zip", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--install", choices=("legacy", "extension"), default="legacy")
    p.add_argument("--block-scipy", action="store_true")
    p.add_argument("--scipy-from-extension", action="store_true")
    p.add_argument("--only", nargs="*", help="run only these checks (names without check_)")
    return p.parse_args(argv)


class NoScipy:
    """A finder that makes ``import scipy`` fail, as on a Blender whose Python has no scipy."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError(f"No module named {name!r} (hidden by run_checks.py --block-scipy)", name=name)
        return None


class ScipyFromExtensions:
    """A finder that takes top-level scipy only from the extensions' site-packages (where Blender puts wheels)."""

    def __init__(self, site):
        self.site = site

    def find_spec(self, name, path=None, target=None):
        if name != "scipy":
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, [self.site])
        if spec is None:
            raise ModuleNotFoundError(f"No module named 'scipy' in {self.site}", name=name)
        return spec


def install(args, bpy):
    import addon_utils

    bpy.context.preferences.use_preferences_save = False
    if args.install == "legacy":
        assert bpy.ops.preferences.addon_install(filepath=args.zip, overwrite=True) == {"FINISHED"}
        bpy.utils.refresh_script_paths()
        name = "camnet"
        mod = addon_utils.enable(name, default_set=True, handle_error=None)
        assert mod is not None, "enabling the add-on failed"
        return name
    ret = bpy.ops.extensions.package_install_files(filepath=args.zip, repo="user_default", enable_on_install=True)
    assert ret == {"FINISHED"}, ret
    name = "bl_ext.user_default.camnet"
    assert name in {a.module for a in bpy.context.preferences.addons}, "the extension is not enabled"
    return name


def main():
    args = parse_args()
    if args.block_scipy:
        sys.meta_path.insert(0, NoScipy())
    import bpy
    import numpy

    if args.scipy_from_extension:
        site = os.path.join(bpy.utils.user_resource("EXTENSIONS"), ".local", "lib",
                            f"python{sys.version_info.major}.{sys.version_info.minor}", "site-packages")
        sys.meta_path.insert(0, ScipyFromExtensions(site))
    report = {"blender": bpy.app.version_string, "python": sys.version.split()[0], "numpy": numpy.__version__,
              "install": args.install, "block_scipy": args.block_scipy, "checks": {}}
    t0 = time.perf_counter()
    name = install(args, bpy)
    report["install_seconds"] = time.perf_counter() - t0
    spec = importlib.util.spec_from_file_location("camnet_checks", CHECKS_FILE)
    checks = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(checks)
    ctx = checks.Ctx(name)
    report["addon_file"] = ctx.module.__file__
    report["core_file"] = ctx.core.__file__
    report["top_level_core_importable"] = importlib.util.find_spec("core") is not None
    todo = checks.NO_SCIPY_CHECKS if args.block_scipy else checks.CHECKS
    if args.only:
        todo = [c for c in todo if c.__name__[len("check_"):] in args.only]
    failed = 0
    for check in todo:
        entry = {"passed": False}
        t = time.perf_counter()
        try:
            numbers = check(ctx)
            entry["passed"] = True
            if numbers:
                entry["numbers"] = numbers
        except BaseException as exc:  # noqa: BLE001 - every failure is reported, then the run goes on
            failed += 1
            entry["error"] = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
        entry["seconds"] = time.perf_counter() - t
        report["checks"][check.__name__[len("check_"):]] = entry
        print(f"camnet check {check.__name__}: {'ok' if entry['passed'] else 'FAILED'} ({entry['seconds']:.2f} s)",
              flush=True)
    scipy = sys.modules.get("scipy")
    report["scipy"] = None if scipy is None else {"version": scipy.__version__, "file": scipy.__file__}
    report["figures"] = ctx.figures
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=1, default=float)
    if failed:
        raise SystemExit(f"camnet: {failed} of {len(todo)} checks failed (see {args.out})")


main()
