from glob import glob

from setuptools import find_packages, setup

package_name = 'pnac_ros'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', sorted(glob('config/*.yaml'))),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='pnac_ros maintainers',
    maintainer_email='maintainers@pnac-ros.org',
    description='Safe online gain tuning with Projected Natural Actor-Critic for ROS 2.',
    license='Apache-2.0',
    extras_require={'test': ['pytest', 'pytest-timeout', 'hypothesis']},
    entry_points={
        'console_scripts': [
            'pnac = pnac_ros.cli:main',
            'simulator = pnac_ros.nodes.simulator:main',
            'controller = pnac_ros.nodes.controller:main',
            'learner = pnac_ros.nodes.learner:main',
            'recorder = pnac_ros.nodes.recorder:main',
            'bringup = pnac_ros.graph.bringup:main',
            'plant = pnac_ros.nodes.plant:main',
            'param_tuner = pnac_ros.nodes.param_tuner:main',
        ],
    },
)
