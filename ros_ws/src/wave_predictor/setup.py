from glob import glob

from setuptools import find_packages, setup

package_name = 'wave_predictor'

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
        'Adaptive FFT + Kalman deck-motion predictor (Eq. 10-25), baselines '
        '(persistence, AR), the predictor registry and plugins, and predictor nodes.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fft_kalman_node = wave_predictor.nodes:fft_kalman_main',
            'ar_node = wave_predictor.nodes:ar_main',
            'ar_short_node = wave_predictor.nodes:ar_short_main',
            'persistence_node = wave_predictor.nodes:persistence_main',
        ],
    },
)
