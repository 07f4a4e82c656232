from setuptools import find_packages, setup

package_name = "quarter_car_sim"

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
        "Virtual quarter car of the active air spring HiL: road preview, plant, hydraulic "
        "actuator valve, over pure models of the paper "
        "(eqs. 1-9)."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "road_preview = quarter_car_sim.nodes.road_preview:main",
            "plant = quarter_car_sim.nodes.plant:main",
            "component_test = quarter_car_sim.nodes.plant:component_test_main",
            "actuator_valve = quarter_car_sim.nodes.actuator_valve:main",
        ],
    },
)
