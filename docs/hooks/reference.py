"""
mkdocs hook: the reference pages, generated from the code at every build.

Nothing here is written to ``docs/``: the pages are added to the build as generated files.

- ``reference/parameters.md`` from ``pnac_ros.config.params.PARAMETERS`` (type, default,
  range, choices, meaning) with the nodes that declare each parameter and those where it
  may change at runtime (``pnac_ros.nodes.parameters.NODE_PARAMETERS`` and ``RUNTIME``);
- ``reference/topics.md`` from ``pnac_ros.wire.topics.TOPICS`` (each QoS profile spelt
  out from ``pnac_ros.wire.qos``) and the Foxglove channels from
  ``pnac_ros.live.foxglove_bridge.CHANNELS``;
- ``reference/imports.md``: which package of ``pnac_ros`` imports which, read from the
  source (every ``import`` statement), checked against ``LAYERS``;
- ``reference/api/``: one page per module of ``pnac_ros.core``, rendered by mkdocstrings
  from the docstrings, and an index of them; the pages are also put into the navigation
  in place of its ``reference/api/index.md`` entry.
"""

import ast
import html
import json
from pathlib import Path
import sys

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]
API_INDEX = 'reference/api/index.md'
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


# Characters Markdown would read as markup inside a table cell, as HTML entities.
_ENTITIES = {'|': '&#124;', '*': '&#42;', '[': '&#91;', ']': '&#93;', '`': '&#96;',
             '\\': '&#92;', '\n': ' '}


def _cell(text):
    """Return `text` safe inside a Markdown table cell (it renders as written)."""
    out = html.escape(str(text), quote=False)
    return ''.join(_ENTITIES.get(c, c) for c in out)


def _code(value):
    """Return `value` as inline code inside a table cell."""
    return '<code>' + _cell(value) + '</code>'


def _table(header, rows):
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    lines += ['| ' + ' | '.join(row) + ' |' for row in rows]
    return '\n'.join(lines) + '\n'


def _kind(default):
    if isinstance(default, list):
        inner = {type(v).__name__ for v in default}
        return 'list of ' + (inner.pop() if len(inner) == 1 else 'values')
    return type(default).__name__


def _shown(value):
    if isinstance(value, (list, bool)) or value is None:
        return json.dumps(value)
    return repr(value)


def _allowed(spec):
    parts = []
    if spec.low is not None and spec.high is not None:
        parts.append(f'{_shown(spec.low)} .. {_shown(spec.high)}')
    elif spec.low is not None:
        parts.append(f'>= {_shown(spec.low)}')
    elif spec.high is not None:
        parts.append(f'<= {_shown(spec.high)}')
    if spec.choices is not None:
        parts.append('one of ' + ', '.join(str(c) for c in spec.choices))
    return '; '.join(parts)


def parameters_page():
    """Return the parameter reference page (Markdown)."""
    from pnac_ros.config.params import PARAMETERS
    from pnac_ros.nodes.parameters import NODE_PARAMETERS, RUNTIME
    rows = []
    for name, spec in PARAMETERS.items():
        nodes = [n for n, names in NODE_PARAMETERS.items() if name in names]
        runtime = [n for n in nodes if name in RUNTIME.get(n, ())]
        rows.append([_code(name), _cell(_kind(spec.default)), _code(_shown(spec.default)),
                     _cell(_allowed(spec)), _cell(', '.join(nodes)),
                     _cell(', '.join(runtime) if runtime else 'no'), _cell(spec.description)])
    nodes = [[_cell(n), _cell(', '.join(RUNTIME.get(n, ())) or '(none)'),
              _cell(', '.join(names))] for n, names in NODE_PARAMETERS.items()]
    return (
        '# Parameter reference\n\n'
        'Generated from `pnac_ros.config.params.PARAMETERS` (the one table every node, '
        '`pnac experiment` and the parameter files use) and from '
        '`pnac_ros.nodes.parameters.NODE_PARAMETERS` / `RUNTIME` (which node declares '
        'which parameter, and which of them may be set while the node runs: every other '
        'one is read-only). A range `low .. high` is inclusive; a float must also be '
        'finite; a list must be non-empty. A bad value at start-up stops the node with an '
        'error naming the parameter; a bad value set at runtime is rejected with the '
        'reason. The in-process runner (`pnac experiment`) reads the same files, merging '
        'the `/**`, `learner` and `controller` sections.\n\n'
        + _table(['parameter', 'type', 'default', 'allowed', 'nodes', 'may change at runtime',
                  'meaning'], rows)
        + '\n## By node\n\n'
        + _table(['node', 'may change at runtime', 'parameters'], nodes))


def _profile(name):
    from pnac_ros.wire import qos
    from rclpy.qos import HistoryPolicy
    profile = getattr(qos, name)
    history = ('keep_all' if profile.history == HistoryPolicy.KEEP_ALL
               else f'keep_last {profile.depth}')
    return (f'{name}: {profile.reliability.name.lower()}, '
            f'{profile.durability.name.lower()}, {history}')


def topics_page():
    """Return the topic reference page (Markdown)."""
    from pnac_ros.live.foxglove_bridge import CHANNELS
    from pnac_ros.wire.topics import TOPICS
    rows = [[_code(t.name), _cell(t.msg_type), _cell(_profile(t.qos)),
             _cell(', '.join(t.publishers)), _cell(', '.join(t.subscribers)),
             _cell(t.meaning)] for t in TOPICS]
    channels = [[_code(name), _cell(', '.join(schema.get('properties', {})))]
                for name, schema in CHANNELS.items()]
    return (
        '# Topic reference\n\n'
        'Generated from the wire contract, `pnac_ros.wire.topics.TOPICS`, with each QoS '
        "profile of `pnac_ros.wire.qos` spelt out (the writer's profile; a reader may "
        'ask for a compatible deeper queue). Publishers and subscribers are ROS node '
        'names: `bringup` is the monitor node of `pnac bringup`, `foxglove` the bridge of '
        '`pnac foxglove`. Not listed per row: `pnac monitor` (node `pnac_monitor`) '
        'subscribes to every topic that has a publisher and `pnac replay` (node `replay`) '
        'publishes every topic of a bag. A joint task names its own plant command, '
        'reference and reward topics in its task file '
        '([tuning your own robot](../own-robot.md)). The tags, layouts and start-up '
        'rules of these topics are described in [the architecture](../architecture.md).'
        '\n\n'
        + _table(['topic', 'type', 'QoS', 'publishers', 'subscribers', 'meaning'], rows)
        + '\n## Foxglove channels\n\n'
        'The Foxglove WebSocket of `pnac foxglove` is not a ROS transport: its JSON '
        'channels (`pnac_ros.live.foxglove_bridge.CHANNELS`) and their fields '
        '(see [live views](../live-views.md)):\n\n'
        + _table(['channel', 'fields'], channels))


# The layers of architecture.md ("Layers"): a package may import only lower ones.
LAYERS = {'core': 0, 'wire': 0, 'config': 1, 'sims': 2, 'toy': 2, 'bags': 2, 'live': 2,
          'experiment': 3, 'nodes': 3, 'graph': 4, 'cli': 5}


def _package_of(path):
    parts = path.relative_to(ROOT / 'pnac_ros').parts
    if len(parts) == 1:
        return 'pnac_ros' if path.stem == '__init__' else path.stem
    return parts[0]


def _checker_only(tree):
    """Return the ids of the import nodes of `tree` inside ``if TYPE_CHECKING:`` blocks."""
    found = set()
    for node in ast.walk(tree):
        test = node.test if isinstance(node, ast.If) else None
        if (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING') or (
                isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING'):
            found.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return found


def _imports():
    """
    Return {package: (pnac_ros packages, third-party modules, typing-only packages)}.

    Read from the source. The third set holds the pnac_ros packages imported only inside
    ``if TYPE_CHECKING:`` blocks: for the type checker, never at run time.
    """
    found = {}
    for path in sorted((ROOT / 'pnac_ros').rglob('*.py')):
        package = _package_of(path)
        own, other, typing = found.setdefault(package, (set(), set(), set()))
        tree = ast.parse(path.read_text(), str(path))
        checker = _checker_only(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and not node.level:
                modules = [node.module]
            elif isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            else:
                continue
            for module in modules:
                top = module.split('.')
                if top[0] == 'pnac_ros' and len(top) > 1:
                    (typing if id(node) in checker else own).add(top[1])
                elif top[0] != 'pnac_ros' and top[0] not in sys.stdlib_module_names:
                    other.add(top[0])
    for own, _, typing in found.values():
        typing -= own
    return found


def _against(package, own):
    """Return the imports of `package` that break the layers (a list of notes)."""
    if package == 'pnac_ros':
        return []
    if package not in LAYERS:
        return ['(not in the layers)']
    return [p for p in sorted(own) if LAYERS.get(p, 99) >= LAYERS[package]]


def imports_page():
    """Return the import map of the package (Markdown)."""
    rows, broken = [], 0
    for package, (own, other, typing) in sorted(_imports().items()):
        own.discard(package)
        typing.discard(package)
        against = _against(package, own)
        broken += len(against)
        rows.append([_code(package), _cell(LAYERS.get(package, '')),
                     _cell(', '.join(sorted(own)) or '(none)'),
                     _cell(', '.join(against) or 'none'),
                     _cell(', '.join(sorted(typing)) or '(none)'),
                     _cell(', '.join(sorted(other, key=str.lower)) or '(none)')])
    verdict = ('No import goes against the layers.' if not broken else
               f'**{broken} imports go against the layers** (column "against the layers").')
    return (
        '# Import map\n\n'
        'Generated from every `import` statement under `pnac_ros/` (also those inside '
        'functions): which of its packages each package imports, which of those go '
        'against [the layers](../architecture.md#layers) (a package may import only '
        'packages of a lower layer; layer 0 is the bottom), which it imports only for '
        'the type checker (inside `if TYPE_CHECKING:`, never at run time: such an import '
        'names types, and is not held against the layers), and which packages it '
        f'imports from outside the standard library. {verdict}\n\n'
        + _table(['package', 'layer', 'imports from pnac_ros', 'against the layers',
                  'for the type checker only', 'imports from outside'], rows))


def _source(module):
    """Return the source file of dotted module name `module` (a package's __init__.py)."""
    path = ROOT.joinpath(*module.split('.'))
    return path / '__init__.py' if path.is_dir() else path.with_suffix('.py')


def core_modules():
    """Return the dotted names of the modules and subpackages of pnac_ros.core."""
    core, names = ROOT / 'pnac_ros' / 'core', []
    for path in sorted(core.rglob('*.py')):
        if path == core / '__init__.py':
            continue            # the package re-exports its modules' names: the index
        rel = path.relative_to(ROOT)
        parts = rel.parent.parts if path.name == '__init__.py' else rel.with_suffix('').parts
        names.append('.'.join(parts))
    return sorted(names)


def _summary(module):
    path = _source(module)
    doc = ast.get_docstring(ast.parse(path.read_text())) or ''
    return doc.strip().splitlines()[0] if doc.strip() else ''


def _api_path(module):
    return 'reference/api/' + module.removeprefix('pnac_ros.core.').replace('.', '/') + '.md'


def api_pages():
    """Return {path: Markdown} of the core API pages and their index."""
    pages = {_api_path(m): f'# `{m}`\n\n::: {m}\n' for m in core_modules()}
    rows = [[f'[`{m}`]({_api_path(m).removeprefix("reference/api/")})', _cell(_summary(m))]
            for m in core_modules()]
    package = ast.get_docstring(ast.parse((ROOT / 'pnac_ros/core/__init__.py').read_text()))
    pages[API_INDEX] = (
        '# Core API\n\n'
        f'`pnac_ros.core`: {package}\n\n'
        'Rendered from the docstrings of every module at build time (mkdocstrings). The '
        'package re-exports the public names of these modules (`from pnac_ros.core import '
        'SafeRegionBuilder, project`); [the core library](../../core.md) shows them in '
        'use.\n\n' + _table(['module', 'what it holds'], rows))
    return pages


def pages():
    """Return {path: Markdown} of every generated page."""
    out = {'reference/parameters.md': parameters_page(), 'reference/topics.md': topics_page(),
           'reference/imports.md': imports_page()}
    out.update(api_pages())
    return out


def _expand(nav):
    """Replace the API index entry of `nav` with the index and one entry per module."""
    for i, item in enumerate(nav):
        if isinstance(item, dict):
            for title, value in item.items():
                if value == API_INDEX:
                    modules = [{m.removeprefix('pnac_ros.core.'): _api_path(m)}
                               for m in core_modules()]
                    nav[i] = {title: [API_INDEX] + modules}
                elif isinstance(value, list):
                    _expand(value)


def on_config(config):
    """Put the core API pages into the navigation."""
    if config.get('nav'):
        _expand(config['nav'])
    return config


def on_files(files, config):
    """Add the generated pages to the build."""
    for path, text in pages().items():
        files.append(File.generated(config, path, content=text))
    return files
