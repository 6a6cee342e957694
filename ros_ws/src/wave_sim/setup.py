from glob import glob

from setuptools import find_packages, setup

package_name = 'wave_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='wavecomp team',
    maintainer_email='wavecomp@example.org',
    description=(
        'PyBullet co-simulation of the sea, ship, 3-DOF wave platform and 6-DOF Stewart '
        'platform, with sensor and actuator models.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wave_sim_node = wave_sim.wave_sim_node:main',
            'oracle_node = wave_sim.oracle:main',
        ],
        # the oracle is an ordinary predictor plugin that lives with the simulator (issue 16)
        'wavecomp.predictors': ['oracle = wave_sim.oracle:ORACLE'],
    },
)
