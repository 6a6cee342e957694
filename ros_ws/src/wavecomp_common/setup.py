from glob import glob

from setuptools import find_packages, setup

package_name = 'wavecomp_common'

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
        'Shared topic contract of the wavecomp graph: config dataclass validation, ROS parameter '
        'declaration from dataclasses, pose conversions, diagnostics.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [],
    },
)
