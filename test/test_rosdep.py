"""
Every dependency key of package.xml resolves with rosdep's published rules for Jazzy.

``rosdep install --from-paths src --ignore-src -y`` (the README's line) stops at the first key
it cannot resolve. The rules are ros/rosdistro's ``base.yaml`` / ``python.yaml`` and the list
of Jazzy packages, in ``../shared/data/rosdep`` beside the clone (``FORROCKET_SHARED``
overrides where ``shared`` is). A key resolves as rosdep resolves it on Ubuntu noble (Jazzy's
platform): a package released into Jazzy, or a rule with an ``ubuntu`` entry for noble (a
list of apt packages, ``'*'`` unless noble is null, or a ``pip:`` rule).
"""
import os
from pathlib import Path
import re
import xml.etree.ElementTree as ET

import pytest
import yaml

REPO = Path(__file__).resolve().parent.parent
SHARED = Path(os.environ.get('FORROCKET_SHARED') or REPO.parent / 'shared')
RULES = SHARED / 'data' / 'rosdep'
DEPEND_TAGS = ('depend', 'build_depend', 'build_export_depend', 'exec_depend', 'test_depend',
               'buildtool_depend', 'doc_depend')

pytestmark = pytest.mark.skipif(not (RULES / 'base.yaml').is_file(),
                                reason=f'no rosdep rules at {RULES} (../shared beside the clone)')


def package_keys():
    """Return the dependency keys of package.xml, in order."""
    root = ET.parse(REPO / 'package.xml').getroot()
    return [e.text.strip() for e in root if e.tag in DEPEND_TAGS]


def _load_rules():
    # libyaml's safe loader when PyYAML has it (the same mappings, 7x faster on these 490 KB)
    loader = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
    rules = {}
    for name in ('base.yaml', 'python.yaml'):
        rules.update(yaml.load((RULES / name).read_text(encoding='utf-8'), Loader=loader))
    return rules


def noble_rule(rule):
    """
    Return what rosdep installs for a rule on Ubuntu noble, or None if nothing resolves.

    ``rule`` is a key's value in the rule files: ``{os: spec}``; an Ubuntu spec is a list of
    apt packages, a ``{pip: {packages: [...]}}`` rule, or ``{codename: spec}`` with ``'*'``
    standing for the codenames not listed (a null codename entry: not available there).
    """
    spec = (rule or {}).get('ubuntu')
    if isinstance(spec, dict) and not ({'pip', 'apt', 'source'} & set(spec)):
        spec = spec['noble'] if 'noble' in spec else spec.get('*')
    if isinstance(spec, dict) and 'pip' in spec:
        packages = tuple(spec['pip'].get('packages') or ())
        return ('pip', packages) if packages else None
    if isinstance(spec, dict) and 'apt' in spec:
        spec = spec['apt'].get('packages')
    if isinstance(spec, list) and spec:
        return ('apt', tuple(spec))
    return None


@pytest.fixture(scope='module')
def rosdep():
    """(Jazzy package names, rule table)."""
    jazzy = set((RULES / 'jazzy-packages.txt').read_text(encoding='utf-8').split())
    return jazzy, _load_rules()


def test_the_resolver_reads_rules_as_rosdep_does(rosdep):
    jazzy, rules = rosdep
    assert 'rclpy' in jazzy and 'launch_ros' in jazzy and 'ros2launch' in jazzy
    assert noble_rule(rules['python3-numpy']) == ('apt', ('python3-numpy',))
    assert noble_rule(rules['python3-rosbags-pip']) == ('pip', ('rosbags',))
    # the keys the issue found broken: no such key / a null rule on noble
    assert 'python3-pymavlink' not in rules and 'python3-ambiance-pip' not in rules
    assert noble_rule({'ubuntu': {'*': ['x'], 'noble': None}}) is None
    assert noble_rule({'ubuntu': {'focal': ['x']}}) is None
    assert noble_rule({'debian': ['x']}) is None


def test_every_package_xml_key_resolves_on_jazzy(rosdep):
    jazzy, rules = rosdep
    keys = package_keys()
    assert len(keys) >= 20 and 'rclpy' in keys
    unresolved = [k for k in keys if k not in jazzy and noble_rule(rules.get(k)) is None]
    assert not unresolved, f'rosdep cannot resolve {unresolved} for Jazzy on Ubuntu noble'
    # the Python libraries the node imports are among them, by their published keys
    assert {'python3-pymavlink-pip', 'python3-rosbags-pip', 'python3-numpy',
            'python3-yaml'} <= set(keys)


def test_the_readme_rosdep_line_is_the_one_that_resolves():
    text = (REPO / 'README.md').read_text(encoding='utf-8')
    lines = [m.group(0) for m in re.finditer(r'^rosdep install .*$', text, re.M)]
    assert lines, 'README has no rosdep install line'
    for line in lines:
        assert '--from-paths src' in line and '--ignore-src' in line and ' -y' in line, line
        assert '--skip-keys' not in line, f'{line}: every key resolves, none to skip'
    # the README does not tell users a key of ours may fail to resolve
    assert 'may not resolve through rosdep' not in text
