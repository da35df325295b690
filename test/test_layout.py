"""The installed layout is the one `ros2 run` uses: ament index markers, share/<pkg>/package.xml
and every console script at lib/<pkg>/<exe>, runnable with --help."""
import ast
import os
import re
import subprocess
import xml.etree.ElementTree as ET

import pytest

from conftest import INSTALL, REPO

PYTHON_PACKAGES = ["interaction_learning", "nao_retarget", "nao_sim_bridge"]
ALL_PACKAGES = ["interaction_msgs"] + PYTHON_PACKAGES


def console_scripts(pkg):
    """Executable names declared in <pkg>/setup.py entry_points (parsed, not executed)."""
    tree = ast.parse((REPO / pkg / "setup.py").read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Dict):
            for k, v in zip(node.keys, node.values):
                if isinstance(k, ast.Constant) and k.value == "console_scripts":
                    names += [e.value.split("=")[0].strip() for e in v.elts]
    return names


@pytest.mark.parametrize("pkg", ALL_PACKAGES)
def test_ament_index_and_package_xml(pkg):
    prefix = INSTALL / pkg
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg
    assert marker.is_file(), f"{marker} missing: `ros2 run {pkg} ...` would not find the package"
    xml = ET.parse(prefix / "share" / pkg / "package.xml").getroot()
    assert xml.findtext("name") == pkg
    assert (REPO / pkg / "package.xml").read_text() == (prefix / "share" / pkg / "package.xml").read_text()


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_executables_where_ros2_run_looks(pkg, installed_env):
    for exe in console_scripts(pkg):
        path = INSTALL / pkg / "lib" / pkg / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"
        out = subprocess.run([str(path), "--help"], env=installed_env, capture_output=True,
                             text=True, timeout=60)
        assert out.returncode == 0, f"{exe} --help failed: {out.stderr[-2000:]}"
        assert "usage" in out.stdout.lower(), f"{exe} --help printed no usage"
        # Parameters are named as `ros2 param` and `-p` take them (no `~`; `~/` is for services).
        assert not re.search(r"~[a-z]", out.stdout), f"{exe} --help writes a parameter with '~'"


def test_setup_bash_exposes_packages():
    text = (INSTALL / "setup.bash").read_text()
    assert "local_setup" in text
    for pkg in ALL_PACKAGES:
        assert (INSTALL / pkg / "share" / pkg / "package.sh").exists() or \
               (INSTALL / pkg / "share" / pkg / "package.dsv").exists()


def test_message_types_importable_from_install():
    import interaction_msgs.msg as m
    assert "install/interaction_msgs" in m.__file__.replace(os.sep, "/")
