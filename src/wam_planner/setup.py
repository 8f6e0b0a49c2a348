from glob import glob

from setuptools import find_packages, setup

package_name = "wam_planner"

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
        "Optimal joint trajectories with the end-effector held on a surface: Newton's method on the discretized constrained variational problem, then constraint-preserving interpolation (thesis ch. 2)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "planner_node = wam_planner.planner_node:main",
            "example_2_1 = wam_planner.examples.example_2_1:main",
            "example_2_2 = wam_planner.examples.example_2_2:main",
            "example_2_3 = wam_planner.examples.example_2_3:main",
        ]
    },
)
