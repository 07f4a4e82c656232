from setuptools import find_packages, setup

package_name = "hil_runtime"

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
        "The shared runtime of the HiL graph's nodes: wiring, vocabulary, topic contract, the "
        "loop node base with its pacing, wait-set loop and diagnostics, parameter machinery, "
        "and the clock/recorder node sim_clock with its bag writer."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "sim_clock = hil_runtime.sim_clock:main",
        ],
    },
)
