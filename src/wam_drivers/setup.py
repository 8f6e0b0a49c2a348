from glob import glob

from setuptools import find_packages, setup

package_name = "wam_drivers"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="WAM suite maintainers",
    maintainer_email="wam-suite@example.org",
    description=(
        "ServoToGo/resolver motor I/O driver with simulated backend, Kalman joint velocity estimator, JR3 force node with gravity compensation and RLS payload calibration (thesis §4.5.1, appendix C)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "stg_driver_node = wam_drivers.stg_driver_node:main",
            "pose_sequence = wam_drivers.pose_sequence:entry_point",
            "velocity_estimator_node = wam_drivers.velocity_estimator_node:main",
            "jr3_node = wam_drivers.jr3_node:main",
            "identify_ripple = wam_drivers.identify_ripple:entry_point",
        ]
    },
)
