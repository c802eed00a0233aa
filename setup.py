from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nao_cpg"

# The ROS 2 client library and messages: from a system ROS 2 install (jazzy or newer), or from the
# package index as the ros-* wheels of ROS 2 kilted with `pip install .[ros]`.
ROS_WHEELS = [
    "ros-rclpy>=9.1,<10",
    "ros-rmw-fastrtps-cpp>=9.3,<10",
    "ros-rosgraph-msgs>=2.3,<3",
    "ros-std-msgs>=5.5,<6",
    "ros-std-srvs>=5.5,<6",
    "ros-sensor-msgs>=5.5,<6",
    "ros-geometry-msgs>=5.5,<6",
    "ros-nav-msgs>=5.5,<6",
    "ros-trajectory-msgs>=5.5,<6",
    "ros-diagnostic-msgs>=5.5,<6",
]

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*", "bench"]),
    package_data={"nao_cpg.model": ["nao_h25_v4.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.xml") + glob("config/*.rviz"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        (f"share/{PACKAGE}/urdf", ["urdf/nao.urdf"]),
        (f"share/{PACKAGE}/data/reference_walk", sorted(glob("data/reference_walk/*"))),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy>=1.24,<3",
        "numba>=0.57,<1",
        "scipy>=1.10,<2",
        "pybullet>=3.2.5,<3.3",
        "pygad>=3.3,<4",
        "cmaes>=0.10,<1",
        "rosbags>=0.10,<0.12",
        "matplotlib>=3.7,<4",
        "PyYAML>=6,<7",
        "tqdm>=4.60,<5",
    ],
    extras_require={
        "ros": ROS_WHEELS,
        "test": ["pytest>=7,<10", "pytest-xdist>=3.8,<4", "ruff>=0.6,<1", "colcon-common-extensions>=0.3,<0.4"],
    },
    zip_safe=True,
    maintainer="nao_cpg developers",
    maintainer_email="nao-cpg@example.com",
    description="NAO H25 V4 in pybullet taught to walk by CPGs tuned by a GA, as a ROS 2 node graph",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = nao_cpg.nodes.sim_node:main",
            "walk_node = nao_cpg.nodes.walk_node:main",
            "recorder_node = nao_cpg.nodes.recorder_node:main",
            "replay_node = nao_cpg.nodes.replay_node:main",
            "cpg_node = nao_cpg.nodes.cpg_node:main",
            "ga_node = nao_cpg.nodes.ga_node:main",
            "nao-cpg = nao_cpg.cli:main",
        ],
    },
)
