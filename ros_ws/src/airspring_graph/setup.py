from setuptools import find_packages, setup

package_name = "airspring_graph"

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
    description="The model of the whole HiL graph, without ROS: graph specification, offline "
    "reference, exact linear analysis, the paper's numbers.",
    license="Apache-2.0",
)
