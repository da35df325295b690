from glob import glob

from setuptools import find_packages, setup

package_name = "interaction_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Interaction Learning developers",
    maintainer_email="dev@interaction-learning.invalid",
    description="Bringing the interaction graph up: the launch file and its parameters, the Fast DDS discovery profile, the nodes composed in one process, the launcher of node processes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "composed_inference = interaction_bringup.composed:main",
            "composed_nao = interaction_bringup.composed:main_nao",
        ],
    },
)
