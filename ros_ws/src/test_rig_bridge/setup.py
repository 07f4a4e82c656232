from setuptools import find_packages, setup

package_name = "test_rig_bridge"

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
        "Bridge to the single-axis test rig of the HiL set-up; here a virtual rig: 10 ms "
        "position delay, air spring (linear or thermodynamic), 170 Hz force filter, "
        "safety state machine."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "bridge = test_rig_bridge.node:main",
            "rig_emulator = test_rig_bridge.emulator:main",
        ],
    },
)
