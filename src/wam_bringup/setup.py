from glob import glob

from setuptools import find_packages, setup

package_name = "wam_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="WAM suite maintainers",
    maintainer_email="wam-suite@example.org",
    description=(
        "The WAM suite's node set, launch file, main job (plan, calibrate, execute a compliant-motion task on the simulator), rosbag2 recording and run analysis."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bag_recorder = wam_bringup.recorder_node:main",
            "run_task = wam_bringup.run_task:main",
            "compare_laws = wam_bringup.compare_laws:main",
            "compare_ripple = wam_bringup.compare_ripple:main",
            "analyze_run = wam_bringup.analysis:main",
            "node_container = wam_bringup.node_container:main",
            "hold_cpu_latency = wam_bringup.cpu_latency:main",
        ]
    },
)
