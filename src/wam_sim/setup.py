from glob import glob

from setuptools import find_packages, setup

package_name = "wam_sim"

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
        "1 kHz physics simulator of the 4-DOF WAM in contact, with motor-level I/O: the default robot of the suite."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_node = wam_sim.sim_node:main",
            "sim_figures = wam_sim.figures:main",
            "closed_loop_example = wam_sim.closed_loop_example:main",
        ]
    },
)
