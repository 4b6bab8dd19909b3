"""Package metadata: package.xml validates, and an install carries the ament index marker."""

import os
from pathlib import Path
import shutil
import subprocess
import sys

from catkin_pkg.package import parse_package
import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_validates_with_catkin_pkg():
    package = parse_package(str(ROOT / 'package.xml'))
    package.validate()           # raises InvalidPackage on any error
    assert package.name == 'pnac_ros'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    assert {d.name for d in package.exec_depends} >= {'rclpy', 'std_msgs', 'sensor_msgs'}


def test_versions_agree():
    import pnac_ros
    package = parse_package(str(ROOT / 'package.xml'))
    setup_py = (ROOT / 'setup.py').read_text()
    assert package.version == pnac_ros.__version__
    assert f"version='{package.version}'" in setup_py


def test_setup_cfg_installs_scripts_for_ros2_run():
    import configparser
    cfg = configparser.ConfigParser(interpolation=None)
    assert cfg.read(ROOT / 'setup.cfg')
    assert cfg['develop']['script_dir'] == '$base/lib/pnac_ros'        # in their sections
    assert cfg['install']['install_scripts'] == '$base/lib/pnac_ros'


@pytest.mark.timeout(240)
def test_install_carries_marker_package_xml_and_console_script(tmp_path):
    # Build from a copy so that the source tree gets no build/ or egg-info folders.
    src = tmp_path / 'src'
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(
        '.venv', '.git', 'build', 'install', 'log', 'runs', '*.egg-info', '__pycache__'))
    prefix = tmp_path / 'prefix'
    # --ignore-installed: never uninstall the environment's own (editable) pnac_ros.
    cmd = [sys.executable, '-m', 'pip', 'install', '--no-deps', '--no-build-isolation',
           '--ignore-installed', '--disable-pip-version-check', '-q', '--prefix', str(prefix),
           str(src)]
    env = dict(os.environ, PIP_NO_INDEX='1')
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=200, env=env,
                          cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    share = prefix / 'share'
    assert (share / 'ament_index/resource_index/packages/pnac_ros').is_file()
    assert (share / 'pnac_ros/package.xml').read_text() == (ROOT / 'package.xml').read_text()
    configs = sorted(p.name for p in (ROOT / 'config').glob('*.yaml'))
    assert sorted(p.name for p in (share / 'pnac_ros/config').glob('*.yaml')) == configs
    # every console script of the installed metadata, each naming a function that exists
    import configparser
    import importlib
    entry_points = configparser.ConfigParser(interpolation=None)
    assert entry_points.read(next(prefix.glob('lib/python*/site-packages/pnac_ros-*'
                                              '.dist-info/entry_points.txt')))
    scripts = dict(entry_points['console_scripts'])
    assert {'pnac', 'simulator', 'controller', 'learner', 'recorder', 'bringup'} <= set(scripts)
    for name, target in scripts.items():
        assert (prefix / 'bin' / name).is_file(), name
        module, _, function = target.partition(':')
        assert callable(getattr(importlib.import_module(module.strip()), function.strip()))
    # The ament index finds the package under that prefix, as `ros2 run` does.
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    os.environ['AMENT_PREFIX_PATH'] = str(prefix)
    try:
        assert Path(get_package_prefix('pnac_ros')) == prefix
        assert Path(get_package_share_directory('pnac_ros')) == share / 'pnac_ros'
    finally:
        del os.environ['AMENT_PREFIX_PATH']
