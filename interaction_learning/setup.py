from glob import glob

from setuptools import find_packages, setup

package_name = "interaction_learning"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        # the deprecated name of interaction_bringup's launch file
        ("share/" + package_name + "/launch", glob("launch/deprecated/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="Interaction Learning developers",
    maintainer_email="dev@interaction-learning.invalid",
    description="Learning responsive robot behaviour by imitation: PPCA-IM and PM-IM interaction models, mocap import, MCAP bags, training and the online inference nodes.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "benchmark = interaction_learning.cli.benchmark:main",
            "synthetic_demo = interaction_learning.cli.synthetic_demo:main",
            "bvh_to_bag = interaction_learning.cli.bvh_to_bag:main",
            "import_skeletons = interaction_learning.cli.import_skeletons:main",
            "skeleton_stream_to_bag = interaction_learning.cli.skeleton_stream_to_bag:main",
            "make_sample_bags = interaction_learning.cli.make_sample_bags:main",
            "train = interaction_learning.cli.train:main",
            "evaluate = interaction_learning.cli.evaluate:main",
            "skeleton_ingest = interaction_learning.nodes.skeleton_ingest:main",
            "interaction_inference = interaction_learning.nodes.interaction_inference:main",
            "pipeline = interaction_learning.nodes.deprecated:pipeline",
            "bag_replay = interaction_learning.nodes.bag_replay:main",
            "bag_record = interaction_learning.nodes.bag_record:main",
            "bag_reindex = interaction_learning.cli.bag_reindex:main",
            "interaction_markers = interaction_learning.nodes.interaction_markers:main",
            "delay_monitor = interaction_learning.nodes.delay_monitor:main",
            "teach = interaction_learning.nodes.teach:main",
            "hri_body_stream = interaction_learning.nodes.hri_body_stream:main",
        ],
    },
)
