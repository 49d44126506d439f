"""
Shared fixtures: DDS isolation, and a colcon-built install for end-to-end tests.

Every test run keeps DDS on this host and gets its own ROS_DOMAIN_ID (an explicit
``ROS_DOMAIN_ID`` in the environment wins), so parallel runs do not hear each other. The
variables are set at import time, before any test imports rclpy, and child processes
inherit them.
"""
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGE = 'forrocket_ros'
# The ForRocket sample vehicle (MIT, its notice beside it): test data inside the repository.
SAMPLE_DIR = REPO / 'test' / 'data' / 'forrocket-sample'
SAMPLE = SAMPLE_DIR / 'sample_config_solver.json'

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(20 + os.getpid() % 80))
os.environ.setdefault('PYTHONUNBUFFERED', '1')


def copy_sample(tmp_path: Path) -> Path:
    """Copy the ForRocket sample into ``tmp_path/sample`` (writable); return that folder."""
    d = tmp_path / 'sample'
    shutil.copytree(SAMPLE_DIR, d)
    for p in d.iterdir():
        p.chmod(0o644)
    return d


def colcon_build(workspace: Path) -> Path:
    """Build the package with colcon into ``workspace``; return the package's install prefix."""
    colcon = Path(sys.executable).with_name('colcon')
    result = subprocess.run(
        [str(colcon), '--log-base', str(workspace / 'log'), 'build',
         '--base-paths', str(REPO),
         '--build-base', str(workspace / 'build'),
         '--install-base', str(workspace / 'install')],
        cwd=workspace, capture_output=True, text=True, timeout=300)
    if result.returncode != 0:
        raise RuntimeError(f'colcon build failed ({result.returncode}):\n'
                           f'{result.stdout[-4000:]}\n{result.stderr[-4000:]}')
    return workspace / 'install' / PACKAGE


@pytest.fixture(scope='session')
def sim_install(tmp_path_factory) -> Path:
    """Install prefix of a fresh ``colcon build`` of this repository (isolated layout)."""
    return colcon_build(tmp_path_factory.mktemp('colcon_ws'))


@pytest.fixture(scope='session')
def ros_env(sim_install) -> dict:
    """Environment for subprocesses that run the installed executables, as ``ros2 run`` would."""
    env = dict(os.environ)
    site = sim_install / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}'
    site = site / 'site-packages'
    env['AMENT_PREFIX_PATH'] = os.pathsep.join(
        p for p in (str(sim_install), env.get('AMENT_PREFIX_PATH', '')) if p)
    env['PYTHONPATH'] = os.pathsep.join(
        p for p in (str(site), env.get('PYTHONPATH', '')) if p)
    return env


def executable(prefix: Path, name: str) -> Path:
    """Path of an installed executable, where ``ros2 run forrocket_ros NAME`` finds it."""
    return prefix / 'lib' / PACKAGE / name
