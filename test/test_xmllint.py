"""
package.xml is well-formed XML and a valid format-3 manifest.

ament_xmllint validates against the schema named in the ``xml-model`` instruction, which it
fetches from download.ros.org; this machine has no network, so the manifest is instead parsed
with lxml (well-formedness) and validated by catkin_pkg, the parser rosdep and colcon use, which
enforces the format-3 rules (required elements, dependency tags, export).
"""
from pathlib import Path

from catkin_pkg.package import parse_package
from lxml import etree
import pytest

PACKAGE_XML = Path(__file__).resolve().parent.parent / 'package.xml'


@pytest.mark.linter
@pytest.mark.xmllint
def test_package_xml_well_formed_and_format3():
    tree = etree.parse(str(PACKAGE_XML))
    assert tree.getroot().tag == 'package'
    assert tree.getroot().get('format') == '3'
    pkg = parse_package(str(PACKAGE_XML))   # raises InvalidPackage on any format-3 violation
    pkg.validate()
    assert pkg.name == 'forrocket_ros'
    assert [e.content for e in pkg.exports if e.tagname == 'build_type'] == ['ament_python']
    run_deps = {d.name for d in pkg.exec_depends}
    for dep in ('rclpy', 'sensor_msgs', 'geometry_msgs', 'nav_msgs', 'std_msgs', 'std_srvs',
                'rosgraph_msgs', 'python3-numpy', 'python3-pymavlink-pip'):
        assert dep in run_deps, f'exec_depend {dep} missing'
