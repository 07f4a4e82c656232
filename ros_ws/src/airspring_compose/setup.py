from setuptools import find_packages, setup

package_name = "airspring_compose"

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
        "The composed graph: the five loop nodes and the recorder in one process, one loop."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "compose = airspring_compose.compose:main",
        ],
    },
)
