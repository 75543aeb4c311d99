"""ament_python package suspension_analysis (installable with pip or built with colcon)."""

from glob import glob

from setuptools import find_packages, setup

package_name = "suspension_analysis"

# The executables, named as `ros2 run suspension_analysis <name>` calls them.
EXECUTABLES = {
    "bag_replay": "suspension_analysis.nodes.bag_replay:main",
    "bag_record": "suspension_analysis.nodes.bag_record:main",
    "bag_info": "suspension_analysis.io.cli:main",
    "imu_gps_fusion": "suspension_analysis.nodes.imu_gps_fusion:main",
    "load_estimator": "suspension_analysis.nodes.load_estimator:main",
    "slip_inversion": "suspension_analysis.nodes.slip_inversion:main",
    "simulate_lap": "suspension_analysis.sim.cli:main",
    "bag_to_report": "suspension_analysis.report.cli:main",
    "trackside": "suspension_analysis.trackside:main",
    "live_view": "suspension_analysis.live.server:main",
    "estimators": "suspension_analysis.nodes.estimators:main",
}

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", sorted(glob("config/*.yaml") + glob("config/*.xml")
                                                   + glob("config/*.tir"))),
        ("share/" + package_name + "/launch", sorted(glob("launch/*.py"))),
        ("share/" + package_name + "/msg_defs", sorted(glob("msg_defs/msg/*.msg"))),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    maintainer="suspension_analysis maintainers",
    maintainer_email="maintainers@suspension-analysis.invalid",
    description="Trackside suspension set-up analysis from IMU, GPS and suspension potentiometers.",
    license="Apache-2.0",
    python_requires=">=3.10",
    entry_points={"console_scripts": [f"{name} = {target}" for name, target in EXECUTABLES.items()]},
)
