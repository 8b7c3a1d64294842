"""Build and install hoist_rig_sim as an ament_python package."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'hoist_rig_sim'

# One entry per executable of CONTRACT.md: `ros2 run hoist_rig_sim <name>`.
EXECUTABLES = {
    'rig_simulator': 'hoist_rig_sim.nodes.rig_simulator:main',
    'vfd_controller': 'hoist_rig_sim.nodes.vfd_controller:main',
    'signal_generator': 'hoist_rig_sim.nodes.signal_generator:main',
    'mcap_recorder': 'hoist_rig_sim.nodes.mcap_recorder:main',
    'demo': 'hoist_rig_sim.tools.demo:main',
    'offline': 'hoist_rig_sim.tools._start:offline',
    'compare': 'hoist_rig_sim.tools._start:compare',
    'repair_bag': 'hoist_rig_sim.tools.repair_bag:main',
    # Beyond the contract:
    'paper_figures': 'hoist_rig_sim.tools.paper_figures:main',
}

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE_NAME}']),
        (f'share/{PACKAGE_NAME}', ['package.xml']),
        (f'share/{PACKAGE_NAME}/config', glob('config/*.yaml') + glob('config/*.xml')),
        (f'share/{PACKAGE_NAME}/config/plans', glob('config/plans/*.yaml')),
        (f'share/{PACKAGE_NAME}/msg_docs', glob('msg_docs/*.md')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hoist_rig_sim developers',
    maintainer_email='hoist-rig-sim@example.com',
    description='Emulated hoisting test rig: Galerkin rope model, drive, exciter, accelerometer.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
        # The test kit: pytest finds the fixture `rig` wherever this package is installed.
        'pytest11': ['hoist_rig_sim = hoist_rig_sim.testing'],
    },
)
