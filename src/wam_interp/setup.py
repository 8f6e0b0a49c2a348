from glob import glob

from setuptools import find_packages, setup

package_name = "wam_interp"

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
        "C2 orientation interpolation on SO(3) and S2 by rolling and wrapping (thesis ch. 3)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "interp_node = wam_interp.interp_node:main",
            "galileo_example = wam_interp.examples.galileo:main",
        ]
    },
)
