"""Running Blender (the binary or the bpy wheel's Python) in a subprocess with throw-away user folders."""
import json
import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUN_CHECKS = ROOT / "tests" / "blender" / "run_checks.py"
GUI_CHECK = ROOT / "tests" / "blender" / "gui_check.py"
BLENDER = shutil.which("blender")
XVFB_RUN = shutil.which("xvfb-run")
NO_BLENDER = ("no `blender` binary on PATH: install Debian's package (apt-get install blender python3-scipy xvfb; "
              "tools/test.sh does it when run as root) to run the add-on inside Blender 3.4")
NO_XVFB = "no `xvfb-run` on PATH (apt-get install xvfb): the GUI test needs a virtual display"


def user_env(folder: Path) -> dict:
    """The environment with every Blender user folder inside ``folder`` (nothing touches ~/.config/blender)."""
    env = dict(os.environ)
    for var in ("BLENDER_USER_RESOURCES", "BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_EXTENSIONS",
                "BLENDER_USER_DATAFILES"):
        env[var] = str(folder / var.rsplit("_", 1)[1].lower())
    return env


def run(cmd, folder: Path, report: Path, timeout: float) -> tuple[dict, subprocess.CompletedProcess]:
    folder.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([str(c) for c in cmd], env=user_env(folder), capture_output=True, text=True,
                          timeout=timeout, cwd=str(ROOT))
    out = proc.stdout + proc.stderr
    assert report.exists(), f"no report written (exit {proc.returncode}):\n{out[-6000:]}"
    return json.loads(report.read_text(encoding="utf-8")), proc


def run_checks(prefix: list, zip_path: Path, folder: Path, *extra, timeout: float = 240.0):
    """tests/blender/run_checks.py under ``prefix`` (a Blender binary's or a Python's command line)."""
    report = folder / "report.json"
    data, proc = run([*prefix, RUN_CHECKS, "--", "--zip", zip_path, "--out", report, *extra], folder, report, timeout)
    failed = {k: v.get("error") for k, v in data["checks"].items() if not v["passed"]}
    out = proc.stdout + proc.stderr
    assert not failed, "checks failed:\n" + "\n".join(f"--- {k}\n{v}" for k, v in failed.items())
    assert proc.returncode == 0, f"exit {proc.returncode}:\n{out[-6000:]}"
    assert data["checks"], "no check ran"
    return data, out
