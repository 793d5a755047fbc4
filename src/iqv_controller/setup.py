from setuptools import find_packages, setup

package_name = "iqv_controller"


setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="IQV maintainers",
    maintainer_email="maintainers@users.noreply.iqvmarine.example",
    description="IQV and CL trajectory-tracking controllers and the controller node",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={
        "console_scripts": [
            "controller_node = iqv_controller.controller_node:main",
            "thrust_allocator_node = iqv_controller.thrust_allocator_node:main",
        ],
    },
)
