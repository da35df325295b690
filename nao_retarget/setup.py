import os
import sys

from setuptools import find_packages, setup

package_name = "nao_retarget"
here = os.path.dirname(os.path.abspath(__file__))

# The robot description files are generated at build time from nao_model, their single source
# (never committed), and installed under share/nao_retarget/{urdf,mjcf}/ for RViz, Foxglove and
# MuJoCo users.
sys.path.insert(0, here)
from nao_retarget.export_models import write_all  # noqa: E402

generated = os.path.join("generated")
files = write_all(os.path.join(here, generated))
urdf_files = [os.path.join(generated, os.path.basename(f)) for f in files if f.endswith(".urdf")]
mjcf_files = [os.path.join(generated, os.path.basename(f)) for f in files if f.endswith(".xml")]

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/urdf", urdf_files),
        ("share/" + package_name + "/mjcf", mjcf_files),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Interaction Learning developers",
    maintainer_email="dev@interaction-learning.invalid",
    description="Correspondence from predicted human postures to NAO H25 joint commands: one NAO model source (URDF and MJCF), human forward kinematics, Pinocchio IK.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "retarget = nao_retarget.nodes.retarget:main",
            "pipeline = nao_retarget.nodes.deprecated:pipeline",
            "export_models = nao_retarget.export_models:main",

        ],
    },
)
