from setuptools import find_packages, setup

package_name = "lab_skyhook"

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
    description="An example of a lab's own controller node, in place of the toolkit's.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "skyhook_node = lab_skyhook.node:main",
            "silent_node = lab_skyhook.node:silent",
            "breaking_node = lab_skyhook.node:breaking",
        ],
    },
)
