"""
ament_python build of asoc_ros.

`colcon build` installs the console scripts below into lib/asoc_ros/, which is where
`ros2 run asoc_ros <exe>` looks for them.
"""
from glob import glob
from pathlib import Path
import runpy

from setuptools import find_packages, setup

PACKAGE = 'asoc_ros'

# Every executable `ros2 run asoc_ros <exe>` can start, listed once in
# asoc_ros/executables.py (read as a file: setup.py must not import the package).
CONSOLE_SCRIPTS = runpy.run_path(str(Path(__file__).resolve().parent / 'asoc_ros' /
                                     'executables.py'))['CONSOLE_SCRIPTS']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', glob('config/*.yaml') + glob('config/*.xml')),
        ('share/' + PACKAGE + '/config/studies', glob('config/studies/*.yaml')),
        ('share/' + PACKAGE + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE + '/urdf', glob('urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='asoc_ros maintainers',
    maintainer_email='asoc_ros@example.com',
    description='ASOC omnidirectional robot kinematics, control and MuJoCo emulation',
    license='Apache-2.0',
    tests_require=['pytest'],
    # `design --backend ray` distributes a study over a Ray cluster.
    extras_require={'ray': ['ray>=2.40,<3']},
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in CONSOLE_SCRIPTS.items()],
    },
)
