from glob import glob

from setuptools import find_packages, setup

package_name = "wam_description"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.md")),
        ("share/" + package_name + "/urdf", glob("urdf/*.urdf")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="WAM suite maintainers",
    maintainer_email="wam-suite@example.org",
    description=(
        "The 4-DOF Barrett WAM model (URDF from the reference numbers) and its Pinocchio kinematics/dynamics API, shared by every package."
    ),
    license="Apache-2.0",
    entry_points={"console_scripts": ["generate_urdf = wam_description.urdf:main"]},
)
