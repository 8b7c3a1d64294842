"""Build and install hoist_rig_sim as an ament_python package."""

from glob import glob
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.install_scripts import install_scripts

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
    'study': 'hoist_rig_sim.tools.study:main',
    'identify': 'hoist_rig_sim.tools.identify:main',
    # Beyond the contract:
    'paper_figures': 'hoist_rig_sim.tools.paper_figures:main',
}


class LeanEntryPoints(install_scripts):
    """Executables that import their entry point directly.

    setuptools' wrapper finds the entry point through importlib.metadata (~40 ms of every
    start: a tenth of `offline`'s whole run); the same two lines without it, as pip's wrappers
    are. Only the scripts of EXECUTABLES that setuptools wrote are rewritten.
    """

    def run(self) -> None:
        """Install the scripts as setuptools does, then rewrite the wrappers."""
        super().run()
        for name, target in EXECUTABLES.items():
            path = Path(self.install_dir) / name
            if not path.is_file() or 'EASY-INSTALL-ENTRY-SCRIPT' not in path.read_text():
                continue
            shebang = path.read_text().splitlines()[0]
            module, function = target.split(':')
            path.write_text(
                f'{shebang}\nimport sys\n\nfrom {module} import {function}\n\n'
                f"if __name__ == '__main__':\n    sys.exit({function}())\n"
            )


setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE_NAME}']),
        (f'share/{PACKAGE_NAME}', ['package.xml']),
        (
            f'share/{PACKAGE_NAME}/config',
            glob('config/*.yaml')
            + glob('config/*.xml')
            + glob('config/*.json')
            + glob('config/*.rviz'),
        ),
        (f'share/{PACKAGE_NAME}/config/plans', glob('config/plans/*.yaml')),
        (f'share/{PACKAGE_NAME}/config/studies', glob('config/studies/*.yaml')),
        (f'share/{PACKAGE_NAME}/msg_docs', glob('msg_docs/*.md')),
    ],
    package_data={PACKAGE_NAME: ['py.typed']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='hoist_rig_sim developers',
    maintainer_email='hoist-rig-sim@example.com',
    description='Emulated hoisting test rig: Galerkin rope model, drive, exciter, accelerometer.',
    license='Apache-2.0',
    tests_require=['pytest'],
    cmdclass={'install_scripts': LeanEntryPoints},
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
        # The test kit: pytest finds the fixture `rig` wherever this package is installed.
        'pytest11': ['hoist_rig_sim = hoist_rig_sim.testing'],
    },
)
