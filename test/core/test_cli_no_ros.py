"""The core command line needs no ROS environment, and msfi_core imports no ROS."""
import os
import subprocess
from pathlib import Path

from conftest import ROOT


def clean_env():
    keep = ("HOME", "LANG", "LC_ALL", "TMPDIR")
    env = {k: os.environ[k] for k in keep if k in os.environ}
    env["PATH"] = "/usr/bin:/bin"
    return env


def test_msfi_help_without_sourcing_anything():
    out = subprocess.run([str(ROOT / ".venv" / "bin" / "msfi"), "--help"], env=clean_env(),
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "usage: msfi" in out.stdout


def test_msfi_core_imports_no_ros():
    code = ("import sys, pkgutil, importlib, msfi_core\n"
            "for m in pkgutil.walk_packages(msfi_core.__path__, 'msfi_core.'):\n"
            "    importlib.import_module(m.name)\n"
            "bad = sorted(n for n in sys.modules if n.split('.')[0] in ('rclpy', 'msfi_msgs', 'rosidl_runtime_py', 'ament_index_python'))\n"
            "print(bad); sys.exit(1 if bad else 0)\n")
    out = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-c", code], env=clean_env(),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_no_ros_import_in_msfi_core_sources():
    for path in Path(ROOT, "msfi_core").rglob("*.py"):
        for line in path.read_text().splitlines():
            stripped = line.strip()
            assert not stripped.startswith(("import rclpy", "from rclpy", "import msfi_msgs", "from msfi_msgs")), \
                f"{path}: {stripped}"
