from glob import glob

from setuptools import find_packages, setup

package_name = "wam_hybrid_control"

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
    description=("Joint-space hybrid motion/force controller at 1 kHz (thesis ch. 4)."),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller_node = wam_hybrid_control.controller_node:main",
        ]
    },
)
