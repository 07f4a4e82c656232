from setuptools import find_packages, setup

package_name = "suspension_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="airspring-hil maintainers",
    maintainer_email="maintainers@airspring-hil.org",
    description=(
        "Skyhook / preview / static / state-space controllers of the active air spring "
        "(paper eq. 12) and their H2 design (section 4)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "controller = suspension_controller.node:main",
        ],
    },
)
