"""The files a ROS package carries beside its code: licence, changelog, typing marker, Makefile."""

from __future__ import annotations

from pathlib import Path
import re

from catkin_pkg.package import parse_package
from ros_support import installed_executable

REPO = Path(__file__).resolve().parents[1]


def test_the_licence_file_is_the_one_package_xml_names() -> None:
    package = parse_package(str(REPO / 'package.xml'))
    assert [str(name) for name in package.licenses] == ['Apache-2.0']
    text = (REPO / 'LICENSE').read_text()
    assert 'Apache License' in text and 'Version 2.0, January 2004' in text


def test_the_changelog_is_in_the_ros_format_and_has_this_version() -> None:
    lines = (REPO / 'CHANGELOG.rst').read_text().splitlines()
    assert lines[1] == 'Changelog for package hoist_rig_sim'
    assert lines[0] == lines[2] == '^' * len(lines[1])
    version = parse_package(str(REPO / 'package.xml')).version
    headings = [line for line in lines if re.fullmatch(r'\d+\.\d+\.\d+ \(\d{4}-\d\d-\d\d\)', line)]
    assert any(heading.startswith(f'{version} (') for heading in headings), headings


def test_the_installed_package_is_marked_as_typed() -> None:
    prefix = installed_executable('offline').parents[2]
    assert list(prefix.glob('lib/python3*/site-packages/hoist_rig_sim/py.typed'))


def test_every_phony_make_target_has_a_rule() -> None:
    text = (REPO / 'Makefile').read_text()
    phony = re.search(r'^\.PHONY:(.*)$', text, re.MULTILINE)
    assert phony is not None
    rules = set(re.findall(r'^([\w-]+):', text, re.MULTILINE))
    missing = [name for name in phony.group(1).split() if name not in rules]
    assert not missing, f'.PHONY names targets without a rule: {missing}'
