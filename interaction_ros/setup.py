from setuptools import find_packages, setup

package_name = "interaction_ros"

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
    description="The shared ROS layer of the interaction packages: the node base, declared and validated parameters, run_node, topic and QoS names, stamps, math-thread pinning.",
    license="Apache-2.0",
    entry_points={"console_scripts": []},
)
