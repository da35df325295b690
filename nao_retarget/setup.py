from setuptools import find_packages, setup

package_name = "nao_retarget"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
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
            "export_models = nao_retarget.export_models:main",

        ],
    },
)
