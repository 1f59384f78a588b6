"""ament_python build of asoc_ros: `colcon build` installs the console scripts below into
lib/asoc_ros/, which is where `ros2 run asoc_ros <exe>` looks for them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = 'asoc_ros'

# Every executable `ros2 run asoc_ros <exe>` can start.  The tests read this dict to check
# that colcon installed each one, so add new executables here only.
CONSOLE_SCRIPTS = {
    'isotropy': 'asoc_ros.isotropy:main',
    'sim': 'asoc_ros.sim.node:main',
    'controller': 'asoc_ros.nodes.controller:main',
    'odometry': 'asoc_ros.nodes.odometry:main',
    'terrain_estimator': 'asoc_ros.nodes.terrain_estimator:main',
    'path_follower': 'asoc_ros.nodes.path_follower:main',
    'teleop': 'asoc_ros.nodes.teleop:main',
    'bringup': 'asoc_ros.bringup:main',
    'experiments': 'asoc_ros.experiments:main',
    'record': 'asoc_ros.bag.record:main',
    'replay': 'asoc_ros.bag.replay:main',
}

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='asoc_ros maintainers',
    maintainer_email='asoc_ros@example.com',
    description='ASOC omnidirectional robot kinematics, control and MuJoCo emulation',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in CONSOLE_SCRIPTS.items()],
    },
)
