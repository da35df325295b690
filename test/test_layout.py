"""The installed layout is the one `ros2 run` uses: ament index markers, share/<pkg>/package.xml
and every console script at lib/<pkg>/<exe>, runnable with --help."""
import ast
import os
import re
import subprocess
import xml.etree.ElementTree as ET

import pytest

from conftest import INSTALL, REPO

# In dependency order: interaction_msgs <- interaction_ros <- interaction_learning, nao_retarget,
# nao_sim_bridge <- interaction_bringup.
PYTHON_PACKAGES = ["interaction_ros", "interaction_learning", "nao_retarget", "nao_sim_bridge",
                   "interaction_bringup"]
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


# -- dependencies: every import declared in package.xml, in one direction ---------------------------
# Python modules that are not ROS packages -> the rosdep key a package.xml names for them.
PYTHON_DEPENDENCIES = {"numpy": "python3-numpy", "scipy": "python3-scipy",
                       "matplotlib": "python3-matplotlib", "rosbags": "python3-rosbags-pip",
                       "ruamel": "python3-ruamel.yaml", "mcap": "python3-mcap-pip",
                       "pinocchio": "pinocchio", "daqp": "python3-daqp-pip",
                       "mujoco": "python3-mujoco-pip", "PIL": "python3-pil",
                       "hmmlearn": "python3-hmmlearn-pip", "threadpoolctl": "python3-threadpoolctl",
                       "joblib": "python3-joblib"}


def _guarded(tree):
    """Import nodes inside a ``try`` that catches ImportError (optional: the code works without)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Try) and any(
                h.type is not None and "ImportError" in ast.unparse(h.type) for h in node.handlers):
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt)
                    if isinstance(n, (ast.Import, ast.ImportFrom))}
    return out


def package_imports(pkg) -> dict:
    """{top-level module: {file:line, ...}} that ``pkg``'s code and launch files import (stdlib
    and its own modules left out; so are optional imports, with an ImportError fallback, except
    of the workspace's packages: a guarded import of one still ties the two). setup.py is build
    time."""
    import sys
    files = sorted((REPO / pkg / pkg).rglob("*.py")) + sorted((REPO / pkg).glob("launch/*.py"))
    found = {}
    for f in files:
        tree = ast.parse(f.read_text(), str(f))
        optional = _guarded(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if id(node) in optional and top not in ALL_PACKAGES:
                    continue
                if top not in sys.stdlib_module_names and top != pkg:
                    found.setdefault(top, set()).add(f"{f.relative_to(REPO)}:{node.lineno}")
    return found


def declared_dependencies(pkg) -> set:
    root = ET.parse(REPO / pkg / "package.xml").getroot()
    return {e.text.strip() for e in root if e.tag.endswith("depend") and e.tag != "test_depend"
            and e.tag != "doc_depend" and e.text}


def _cycle(graph):
    """One cycle of ``graph`` ({node: {nodes}}) as a list, or None."""
    state = {}

    def visit(n, path):
        state[n] = "open"
        for m in sorted(graph.get(n, ())):
            if state.get(m) == "open":
                return path[path.index(m):] + [m]
            if m not in state:
                found = visit(m, path + [m])
                if found:
                    return found
        state[n] = "done"
        return None
    for n in sorted(graph):
        if n not in state:
            found = visit(n, [n])
            if found:
                return found
    return None


def test_every_import_is_a_declared_dependency_and_none_runs_in_a_circle():
    """Each package imports only what its package.xml declares (ROS packages by name, Python
    libraries by their rosdep key), so `rosdep install` and colcon's build order are right; the
    workspace packages import each other in one direction only (no circle, declared or not)."""
    ros_modules = {"rclpy", "launch", "launch_ros", "ament_index_python", "rosidl_runtime_py",
                   "rcl_interfaces", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
                   "geometry_msgs", "trajectory_msgs", "visualization_msgs", "diagnostic_msgs",
                   "rosgraph_msgs", "nav_msgs", "tf2_msgs", "naoqi_bridge_msgs", "hri_msgs", *ALL_PACKAGES}
    problems, uses, declares = [], {}, {}
    for pkg in PYTHON_PACKAGES:
        declared = declared_dependencies(pkg)
        declares[pkg] = declared & set(ALL_PACKAGES)
        imports = package_imports(pkg)
        uses[pkg] = set(imports) & set(ALL_PACKAGES)
        for module, where in sorted(imports.items()):
            if module in ros_modules:
                key = module
            elif module in PYTHON_DEPENDENCIES:
                key = PYTHON_DEPENDENCIES[module]
            else:
                problems.append(f"{pkg}: imports {module} ({sorted(where)[0]}), which this test cannot "
                                f"map to a package.xml key: add it to PYTHON_DEPENDENCIES")
                continue
            if key not in declared:
                problems.append(f"{pkg}: imports {module} ({', '.join(sorted(where)[:2])}) but its "
                                f"package.xml does not declare <exec_depend>{key}</exec_depend>")
    assert not problems, "\n".join(problems)
    for graph, what in ((uses, "import"), (declares, "declare (package.xml)")):
        circle = _cycle(graph)
        assert circle is None, f"packages {what} each other in a circle: {' -> '.join(circle)}"
    assert uses["interaction_ros"] == set(), uses                       # the shared ROS layer
    assert uses["interaction_learning"] == {"interaction_msgs", "interaction_ros"}, uses
    assert "interaction_learning" not in uses["nao_sim_bridge"], uses    # the simulator and its node
    assert all("interaction_bringup" not in u for p, u in uses.items()), uses     # the top


# Calls whose string arguments name the package of an executable they start or look up.
STARTERS = {"Node", "Process", "executable", "start", "get_package_prefix",
            "get_package_share_directory", "ComposableNode"}
def started_packages(pkg) -> dict:
    """{workspace package: {file:line}} whose executables (or launch files) ``pkg``'s code and
    launch files start: the package names given to Node(...), Process(...), executable(...),
    ProcessGroup.start(...) and the ament index look-ups."""
    files = sorted((REPO / pkg / pkg).rglob("*.py")) + sorted((REPO / pkg).glob("launch/**/*.py"))
    found = {}
    for f in files:
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if not isinstance(node, ast.Call):
                continue
            name = getattr(node.func, "attr", None) or getattr(node.func, "id", None)
            if name not in STARTERS:
                continue
            for a in list(node.args) + [k.value for k in node.keywords]:
                if isinstance(a, ast.Constant) and a.value in ALL_PACKAGES and a.value != pkg:
                    found.setdefault(a.value, set()).add(f"{f.relative_to(REPO)}:{node.lineno}")
    return found


def test_no_package_starts_an_executable_of_a_package_it_does_not_declare():
    """The launch file, the composed executables and the process launcher live in
    interaction_bringup, which declares every package whose executables it starts; no package
    below starts one of a package above it (the names that moved say so and start nothing)."""
    problems = []
    for pkg in PYTHON_PACKAGES:
        declared = declared_dependencies(pkg)
        for other, where in sorted(started_packages(pkg).items()):
            if other in declared:
                continue
            problems.append(f"{pkg} starts executables of {other} ({', '.join(sorted(where)[:3])}) "
                            f"but its package.xml does not declare <exec_depend>{other}</exec_depend>")
    assert not problems, "\n".join(problems)
    assert started_packages("interaction_bringup").keys() >= {"interaction_learning", "nao_retarget",
                                                              "nao_sim_bridge"}


def _module_graph(pkg) -> dict:
    """{module: {modules of the workspace it imports}} over every file of ``pkg`` (lazy imports
    inside functions too; relative imports resolved)."""
    root = REPO / pkg
    files = {".".join(f.relative_to(root).with_suffix("").parts).removesuffix(".__init__"): f
             for f in (root / pkg).rglob("*.py")}
    graph = {}
    for mod, f in files.items():
        package = mod if f.name == "__init__.py" else mod.rsplit(".", 1)[0]
        targets = set()
        for node in ast.walk(ast.parse(f.read_text(), str(f))):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[:len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([node.module] if node.module else []))
                targets.add(base)
                targets |= {f"{base}.{a.name}" for a in node.names}
        graph[mod] = {t for t in targets if t in files and t != mod}
    return graph


@pytest.mark.parametrize("pkg", PYTHON_PACKAGES)
def test_no_module_imports_itself_through_a_circle(pkg):
    """No two modules of a package import each other, directly or around a loop, not even
    lazily inside a function (e.g. a model and its speed studies: the studies import the model)."""
    graph = _module_graph(pkg)
    # a package's __init__ that hands its modules' names on is not a circle with them
    for mod in graph:
        graph[mod] = {t for t in graph[mod] if not mod.startswith(t + ".")}
    circle = _cycle(graph)
    assert circle is None, f"{pkg}: modules import each other in a circle: {' -> '.join(circle)}"


@pytest.mark.parametrize("pkg,new", [("interaction_learning", "composed_inference"),
                                     ("nao_retarget", "composed_nao")])
def test_the_moved_pipeline_executables_name_the_composed_ones_and_start_nothing(pkg, new, installed_env):
    exe = INSTALL / pkg / "lib" / pkg / "pipeline"
    out = subprocess.run([str(exe), "-p", "x"], env=installed_env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out
    assert out.stderr.strip() == (f"{pkg} pipeline: error: moved to `ros2 run interaction_bringup "
                                  f"{new}` (same arguments)"), out.stderr
    assert out.stdout == ""
    out = subprocess.run([str(exe), "--help"], env=installed_env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and f"usage: ros2 run interaction_bringup {new}" in out.stdout, out
