"""Shared test helper: the bundled rocket's config with a few fields changed."""
import copy
from pathlib import Path

from forrocket_ros.config.loader import default_config_path
from forrocket_ros.config.yaml_reader import config_from_mapping
import yaml

BASE = yaml.safe_load(Path(default_config_path()).read_text())


def make_config(**changes):
    """
    Return a SimConfig of the bundled rocket with '__'-separated key changes applied.

    A key such as ``vehicle__aero`` names the nested field ``vehicle: aero:``; a value of
    ``None`` removes the field. The YAML mapping is copied, so ``BASE`` is never changed.
    """
    data = copy.deepcopy(BASE)
    for dotted, value in changes.items():
        node = data
        keys = dotted.split('__')
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        if value is None:
            node.pop(keys[-1], None)
        else:
            node[keys[-1]] = value
    return config_from_mapping(data, '<test>', Path(default_config_path()).parent)
