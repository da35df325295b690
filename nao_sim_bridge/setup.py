from setuptools import find_packages, setup

package_name = "nao_sim_bridge"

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
    description="MuJoCo-simulated NAO H25 driven by ROS 2 joint commands, publishing joint states.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "nao_sim = nao_sim_bridge.nodes.nao_sim:main",

        ],
    },
)
