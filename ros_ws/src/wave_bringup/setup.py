from glob import glob

from setuptools import find_packages, setup

package_name = 'wave_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed'], package_name + '.report': ['page.html']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='wavecomp team',
    maintainer_email='wavecomp@example.org',
    description='Orchestrator CLI (wavecomp), MCAP recorder, replay, experiments and reports.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'wavecomp = wave_bringup.cli:main',
            'recorder_node = wave_bringup.recorder_node:main',
            'live_view_node = wave_bringup.live_node:main',
        ],
    },
)
