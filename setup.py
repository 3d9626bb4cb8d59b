"""ament_python build of salt_ros; also a plain setuptools package for pip-only machines."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "salt_ros"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=[PACKAGE, f"{PACKAGE}.*"]),
    package_data={
        PACKAGE: [
            "models/*/*.pt",
            "models/*/*.json",
            "models/*/*.npz",
            "data/*.yaml",
            "ros/web/*",  # the web_interface node's page
        ]
    },
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/params", glob("params/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="salt_ros maintainers",
    maintainer_email="salt-ros-maintainers@example.org",
    description="SALT reach-avoid goal filtering for ROS 2",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "salt_demo = salt_ros.demo:main",
            "salt_pipeline = salt_ros.pipeline:main",
            "salt_solve_expert = salt_ros.experts.grid_reach_avoid:main",
            "salt_train_bc = salt_ros.learning.bc:main",
            "salt_train_value = salt_ros.learning.value:main",
            "salt_table1 = salt_ros.evaluation.table1:main",
            "salt_report = salt_ros.evaluation.report:main",
            "salt_train_sirl = salt_ros.learning.sirl:main",
            "salt_similarity_report = salt_ros.evaluation.similarity:main",
            "salt_graph = salt_ros.ros.graph:main",
            "salt_session = salt_ros.ros.session:main",
            "salt_replay = salt_ros.ros.replay:main",
            "salt_manip_demos = salt_ros.learning.tabletop_demos:main",
            "salt_manip_bc = salt_ros.learning.tabletop_bc:main",
            "bag_recorder = salt_ros.ros.nodes.bag_recorder:main",
            "sim_bridge = salt_ros.ros.nodes.sim_bridge:main",
            "robot_adapter = salt_ros.ros.nodes.robot_adapter:main",
            "scene_markers = salt_ros.ros.nodes.scene_markers:main",
            "reach_avoid_monitor = salt_ros.ros.nodes.reach_avoid_monitor:main",
            "policy_executor = salt_ros.ros.nodes.policy_executor:main",
            "goal_filter = salt_ros.ros.nodes.goal_filter:main",
            "filter_with_monitor = salt_ros.ros.nodes.filter_with_monitor:main",
            "human_interface = salt_ros.ros.nodes.human_interface:main",
            "web_interface = salt_ros.ros.nodes.web_interface:main",
        ],
        # Tasks, environments and monitors are plugins; the built-in ones register the same way.
        "salt_ros.tasks": ["nav = salt_ros.tasks:NAV", "manip = salt_ros.tasks:MANIP"],
        "salt_ros.envs": ["dubins = salt_ros.envs:dubins", "robosuite = salt_ros.envs:tabletop"],
        "salt_ros.monitors": [
            "salt = salt_ros.safety.monitor:salt_monitor",
            "ensemble = salt_ros.safety.monitor:ensemble_monitor",
            "rewardsum = salt_ros.safety.monitor:rewardsum_monitor",
        ],
    },
)
