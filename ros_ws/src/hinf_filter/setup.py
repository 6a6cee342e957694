from glob import glob

from setuptools import find_packages, setup

package_name = 'hinf_filter'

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
    description='H-infinity filter design for deck motion (Eq. 4-9) and the filter node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': ['hinf_filter_node = hinf_filter.hinf_filter_node:main'],
    },
)
