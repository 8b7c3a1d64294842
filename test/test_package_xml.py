"""package.xml parses and declares every dependency the code imports."""

from __future__ import annotations

import ast
from pathlib import Path
import re

from catkin_pkg.package import parse_package
from contract import EXECUTABLES, EXTRA_EXECUTABLES

REPO = Path(__file__).resolve().parents[1]

# Python module -> rosdep key of package.xml.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba',
    'llvmlite': 'python3-numba',  # numba's compiler, installed with it (model/_aot_build.py)
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-pip',
    'rosbags': 'python3-rosbags-pip',
    'zstandard': 'python3-zstandard',
    'lz4': 'python3-lz4',
    'pytest': 'python3-pytest',  # the installed test kit, hoist_rig_sim.testing
    # studies and identification (requirements/ros-host.txt where rosdep lacks the -pip keys)
    'dask': 'python3-dask-pip',
    'distributed': 'python3-dask-pip',
    'pandas': 'python3-pandas',
    'pyarrow': 'python3-pyarrow-pip',
    'xarray': 'python3-xarray-pip',
    'SALib': 'python3-salib-pip',
    'tqdm': 'python3-tqdm',
}
# Imported only where present (try/except ImportError): no dependency to declare.
OPTIONAL_MODULES = {'pytest_html'}  # the test kit's plots in pytest-html's report
ROS_PACKAGES = {
    'rclpy',
    'ament_index_python',
    'builtin_interfaces',
    'std_msgs',
    'sensor_msgs',
    'geometry_msgs',
    'diagnostic_msgs',
    'std_srvs',
    'rosgraph_msgs',
    'rcl_interfaces',
    'visualization_msgs',
}


def imported_top_level_modules(root: Path) -> set[str]:
    modules: set[str] = set()
    for path in root.rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                modules.update(alias.name.split('.')[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                modules.add(node.module.split('.')[0])
    return modules


def test_package_xml_is_format_3_ament_python() -> None:
    package = parse_package(str(REPO / 'package.xml'))
    assert package.package_format == 3
    assert package.name == 'hoist_rig_sim'
    assert package.get_build_type() == 'ament_python'


def test_every_imported_third_party_module_is_an_exec_depend() -> None:
    package = parse_package(str(REPO / 'package.xml'))
    exec_depends = {dep.name for dep in package.exec_depends}
    imported = imported_top_level_modules(REPO / 'hoist_rig_sim')
    missing = []
    for module in sorted(imported):
        key = ROSDEP_KEYS.get(module, module if module in ROS_PACKAGES else None)
        if key is not None and key not in exec_depends:
            missing.append(f'{module} -> {key}')
    unknown = sorted(
        m
        for m in imported
        if m not in ROSDEP_KEYS
        and m not in ROS_PACKAGES
        and m not in OPTIONAL_MODULES
        and not _is_stdlib_or_own(m)
    )
    assert not missing, f'imported but not declared: {missing}'
    assert not unknown, f'imports with no rosdep key known to this test: {unknown}'


def test_setup_py_installs_the_contract_executables_and_our_extras() -> None:
    text = (REPO / 'setup.py').read_text()
    names = set(re.findall(r"^\s+'(\w+)': 'hoist_rig_sim\.[\w.]+:\w+',$", text, re.MULTILINE))
    assert names == set(EXECUTABLES) | set(EXTRA_EXECUTABLES)


def test_setup_cfg_puts_scripts_where_ros2_run_looks() -> None:
    text = (REPO / 'setup.cfg').read_text()
    assert 'install_scripts=$base/lib/hoist_rig_sim' in text
    assert 'script_dir=$base/lib/hoist_rig_sim' in text


def _is_stdlib_or_own(module: str) -> bool:
    import sys

    return module in sys.stdlib_module_names or module in {'hoist_rig_sim', '__future__'}
