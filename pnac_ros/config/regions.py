"""
Safe regions and initial gains from readable YAML over named gains.

The file format (every key is checked; errors name the file and the key)::

    safe_region:
      gains: [kp, kd]                    # the order of theta
      constraints:
        - {bounds: kp, lower: 10.0, upper: 60.0}        # lower <= kp <= upper
        - {l1_pair: [kp, kd], limit: 70.0}               # |kp| + |kd| <= limit
        - {row: {kp: 1.0, kd: 4.0}, upper: 80.0}         # kp + 4 kd <= 80
      initial_gains: {kp: 20.0, kd: 3.0}                 # must lie inside the region
      reference:                                         # optional: the best known gains
        gains: {kp: 50.0, kd: 4.0}                       # inside the region
        note: how they were found                        # for the reader
      reference_noise_free:                              # optional: the same, judged
        gains: {kp: 60.0, kd: 3.5}                       # without exploration noise
        note: how they were found

The reference optima are only read by the experiment's evaluation (``load_reference``):
the fraction of the available improvement that the tuned gains reach, with the training
noise against ``reference`` and noise-free against ``reference_noise_free``.
"""

import math
import os
from pathlib import Path
from typing import Any

import numpy as np
from pnac_ros.core import SafeRegion, SafeRegionBuilder, SafeRegionError
from pnac_ros.core.array_types import FloatArray
import yaml

__all__ = ['beside', 'config_path', 'load_reference', 'load_safe_region', 'load_yaml',
           'parse_safe_region', 'ConfigError']

# the optional reference optima: with the training noise, and without it (module doc)
REFERENCES = ('reference', 'reference_noise_free')


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and key."""


def config_path(name: str | os.PathLike[str]) -> Path:
    """
    Resolve a configuration file name: an existing path, else the package's config/ folder.

    The installed share folder (found through the ament index) is searched first, then the
    source tree's config/ (for editable installs and a plain checkout).
    """
    path = Path(name)
    if path.is_file():
        return path
    candidates: list[Path] = []
    try:
        from ament_index_python.packages import get_package_share_directory
        candidates.append(Path(get_package_share_directory('pnac_ros')) / 'config' / name)
    except Exception:       # not installed through colcon/pip data files: fall through
        pass
    candidates.append(Path(__file__).resolve().parents[2] / 'config' / name)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise ConfigError(f'{name}: no such file (looked in {", ".join(map(str, candidates))})')


def beside(source: str | os.PathLike[str], name: str) -> str:
    """
    Return a file that the file `source` names, resolved beside `source` if it is there.

    A relative name is first looked for in the folder of `source` (a task file's region and
    URDF); otherwise it is kept as it is (then found from the working directory, in config/
    by config_path, or for a URDF in pybullet_data).
    """
    path = Path(name)
    if not path.is_absolute() and (Path(source).parent / path).is_file():
        return str(Path(source).parent / path)
    return name


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(
            float(value)):
        raise ConfigError(f'{where}: expected a finite number, got {value!r}')
    return float(value)


def _gain(value: object, names: list[str], where: str) -> str:
    if not isinstance(value, str) or value not in names:
        raise ConfigError(f'{where}: unknown gain {value!r}; gains are {names}')
    return value


def _constraint(builder: SafeRegionBuilder, item: object, names: list[str], where: str) -> None:
    if not isinstance(item, dict):
        raise ConfigError(f'{where}: expected a mapping, got {item!r}')
    kinds = [k for k in ('bounds', 'l1_pair', 'row') if k in item]
    if len(kinds) != 1:
        raise ConfigError(f'{where}: needs exactly one of bounds, l1_pair, row')
    kind = kinds[0]
    allowed = {'bounds': {'bounds', 'lower', 'upper', 'label'},
               'l1_pair': {'l1_pair', 'limit', 'label'},
               'row': {'row', 'upper', 'label'}}[kind]
    extra = sorted(set(item) - allowed)
    if extra:
        raise ConfigError(f'{where}: unknown key {extra[0]!r} for a {kind} constraint')
    if kind == 'bounds':
        gain = _gain(item['bounds'], names, f'{where}.bounds')
        lower = _number(item['lower'], f'{where}.lower') if 'lower' in item else None
        upper = _number(item['upper'], f'{where}.upper') if 'upper' in item else None
        if lower is None and upper is None:
            raise ConfigError(f'{where}: bounds needs lower, upper or both')
        builder.bounds(gain, lower, upper)
    elif kind == 'l1_pair':
        pair = item['l1_pair']
        if not isinstance(pair, list) or len(pair) != 2:
            raise ConfigError(f'{where}.l1_pair: expected a list of two gains, got {pair!r}')
        gi, gj = (_gain(g, names, f'{where}.l1_pair') for g in pair)
        if 'limit' not in item:
            raise ConfigError(f'{where}: l1_pair needs a limit')
        builder.l1_pair(gi, gj, _number(item['limit'], f'{where}.limit'))
    else:
        coefficients = item['row']
        if not isinstance(coefficients, dict) or not coefficients:
            raise ConfigError(f'{where}.row: expected a mapping of gain to coefficient')
        coefficients = {_gain(g, names, f'{where}.row'): _number(v, f'{where}.row.{g}')
                        for g, v in coefficients.items()}
        if 'upper' not in item:
            raise ConfigError(f'{where}: row needs upper (the right-hand side)')
        builder.row(coefficients, _number(item['upper'], f'{where}.upper'), item.get('label'))


def parse_safe_region(data: object,
                      source: str | os.PathLike[str]) -> tuple[SafeRegion, FloatArray | None]:
    """Build (SafeRegion, initial gains (n,) or None) from the parsed YAML mapping `data`."""
    if not isinstance(data, dict) or 'safe_region' not in data:
        raise ConfigError(f'{source}: missing top-level key safe_region')
    spec = data['safe_region']
    if not isinstance(spec, dict):
        raise ConfigError(f'{source}: safe_region: expected a mapping')
    unknown = sorted(set(spec) - {'gains', 'constraints', 'initial_gains', 'description',
                                  'reference', 'reference_noise_free'})
    if unknown:
        raise ConfigError(f'{source}: safe_region.{unknown[0]}: unknown key')
    names = spec.get('gains')
    if not isinstance(names, list) or not names or not all(isinstance(g, str) for g in names):
        raise ConfigError(f'{source}: safe_region.gains: expected a list of gain names')
    if len(set(names)) != len(names):
        raise ConfigError(f'{source}: safe_region.gains: names repeat')
    constraints = spec.get('constraints')
    if not isinstance(constraints, list) or not constraints:
        raise ConfigError(f'{source}: safe_region.constraints: expected a non-empty list')
    builder = SafeRegionBuilder(names)
    try:
        for i, item in enumerate(constraints):
            _constraint(builder, item, names, f'{source}: safe_region.constraints[{i}]')
        region = builder.build(source=str(source))
    except SafeRegionError as exc:
        raise ConfigError(str(exc) if str(source) in str(exc) else f'{source}: {exc}') from None
    for key in REFERENCES:
        reference = spec.get(key)
        if reference is not None:
            where = f'{source}: safe_region.{key}'
            if not isinstance(reference, dict) or sorted(set(reference) - {'note'}) != ['gains']:
                raise ConfigError(f'{where}: expected a mapping with gains (and a note)')
            _named_gains(reference['gains'], names, region, f'{where}.gains')
    initial = spec.get('initial_gains')
    if initial is None:
        return region, None
    return region, _named_gains(initial, names, region, f'{source}: safe_region.initial_gains')


def _named_gains(values: object, names: list[str], region: SafeRegion,
                 where: str) -> FloatArray:
    """Return the gains vector (n,) of a {name: value} mapping that must lie inside `region`."""
    if not isinstance(values, dict) or sorted(values) != sorted(names):
        raise ConfigError(f'{where}: expected a value for every gain {names}')
    theta = np.array([_number(values[g], f'{where}.{g}') for g in names])
    if not region.contains(theta):
        rows = ', '.join(region.row_labels[i] for i in region.violated_rows(theta))
        raise ConfigError(f'{where}: outside the safe region (violates {rows})')
    return theta


def load_yaml(name: str | os.PathLike[str]) -> tuple[Path, Any]:
    """Return (path, parsed YAML) of a configuration file; ConfigError naming the file."""
    path = config_path(name)
    try:
        return path, yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f'{path}: not valid YAML: {exc}') from None
    except OSError as exc:
        raise ConfigError(f'{path}: cannot be read: {exc}') from None


def load_safe_region(name: str | os.PathLike[str]) -> tuple[SafeRegion, FloatArray | None]:
    """Load a safe-region YAML file (a path or a name in config/): (region, initial gains)."""
    path, data = load_yaml(name)
    return parse_safe_region(data, path)


def load_reference(name: str | os.PathLike[str],
                   noise_free: bool = False) -> tuple[FloatArray | None, str]:
    """
    Return (reference gains (n,) or None, its note) of a safe-region YAML file, validated.

    ``noise_free``: the optimum judged without exploration noise (``reference_noise_free``)
    instead of with the training noise (``reference``); None when the file has none.
    """
    path, data = load_yaml(name)
    region, _ = parse_safe_region(data, path)
    key = REFERENCES[1] if noise_free else REFERENCES[0]
    reference = data['safe_region'].get(key)
    if reference is None:
        return None, ''
    gains = _named_gains(reference['gains'], region.gain_names, region,
                         f'{path}: safe_region.{key}.gains')
    return gains, str(reference.get('note', ''))
