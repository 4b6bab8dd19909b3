"""The user guide: a strict build, complete generated references, links that resolve."""

import ast
import html
import importlib.util
import json
from pathlib import Path
import re
import shutil
import subprocess
import sys

from pnac_ros.config.params import PARAMETERS
from pnac_ros.core import __all__ as CORE_NAMES
from pnac_ros.live.foxglove_bridge import CHANNELS
from pnac_ros.nodes.parameters import NODE_PARAMETERS, RUNTIME
from pnac_ros.wire import qos
from pnac_ros.wire.topics import FLOAT64_MULTI_ARRAY, topic, TOPICS
from pnac_ros.wire.type_names import message_class, TOPIC_TYPES
import pytest
from rclpy.qos import QoSProfile
import yaml

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / 'docs'
BUILD_SECONDS = 240
# A topic name as a string literal: /pnac/... (or pnac/..., relative to the root namespace)
# and the standard topics the graph uses.
TOPIC_LITERAL = re.compile(r'/?pnac/[a-z_]+(/[a-z_]+)*|/clock|/?joint_states|/diagnostics')
# Foxglove channels are not ROS topics; only the bridge names them.
FOXGLOVE = ROOT / 'pnac_ros' / 'live' / 'foxglove_bridge.py'
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)(?:\s+"[^"]*")?\)')


def mkdocs_build(config, site):
    """Run ``mkdocs build --strict`` of `config` into `site`; return the finished process."""
    return subprocess.run([sys.executable, '-m', 'mkdocs', 'build', '--strict', '-f',
                           str(config), '-d', str(site)], cwd=ROOT, capture_output=True,
                          text=True, timeout=BUILD_SECONDS)


@pytest.fixture(scope='module')
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp('site')
    done = mkdocs_build(ROOT / 'mkdocs.yml', out)
    assert done.returncode == 0, done.stdout + done.stderr
    return out


def page_text(site, path):
    """Return the visible text of built page `path` (tags removed, entities decoded)."""
    raw = (site / path / 'index.html').read_text()
    return ' '.join(html.unescape(re.sub(r'<[^>]+>', ' ', raw)).split())


def code_cells(site, path):
    """Return the set of texts in <code> elements of built page `path`."""
    raw = (site / path / 'index.html').read_text()
    return {html.unescape(re.sub(r'<[^>]+>', '', c)) for c in
            re.findall(r'<code[^>]*>(.*?)</code>', raw, re.DOTALL)}


def table_rows(site, path, until=None):
    """
    Return {first cell: [cell texts]} of the table rows of built page `path`.

    With `until`, only of the tables before the first occurrence of that text.
    """
    raw = (site / path / 'index.html').read_text()
    if until is not None:
        raw = raw[:raw.index(until)]
    rows = {}
    for row in re.findall(r'<tr>(.*?)</tr>', raw, re.DOTALL):
        cells = [' '.join(html.unescape(re.sub(r'<[^>]+>', '', c)).split())
                 for c in re.findall(r'<td[^>]*>(.*?)</td>', row, re.DOTALL)]
        if cells:
            rows[cells[0]] = cells
    return rows


@pytest.mark.timeout(BUILD_SECONDS + 60)
def test_strict_build_succeeds(site):
    for page in ('index.html', 'safety/index.html', 'reference/parameters/index.html',
                 'reference/topics/index.html', 'reference/imports/index.html',
                 'reference/api/index.html', 'figures/ubot_gain_trace.png',
                 'foxglove/pnac_layout.json'):
        assert (site / page).is_file(), page
    assert not (site / 'hooks').exists()


@pytest.mark.timeout(BUILD_SECONDS + 60)
def test_every_parameter_is_on_the_parameter_page(site):
    text = page_text(site, 'reference/parameters')
    codes = code_cells(site, 'reference/parameters')
    for name, spec in PARAMETERS.items():
        assert name in codes, name
        assert ' '.join(spec.description.split()) in text, name
    rows = table_rows(site, 'reference/parameters')
    for name, spec in PARAMETERS.items():
        nodes = [n for n, names in NODE_PARAMETERS.items() if name in names]
        runtime = [n for n in nodes if name in RUNTIME.get(n, ())]
        _, kind, default, allowed = rows[name][:4]
        python_type = type(spec.default).__name__
        assert kind.split()[0] == python_type, name
        assert shown_value(default) == spec.default, name
        for bound in (spec.low, spec.high):
            assert bound is None or repr(bound) in allowed.split(), name
        assert all(str(c) in allowed.split('one of ')[-1].split(', ')
                   for c in spec.choices or ()), name
        assert rows[name][4] == ', '.join(nodes), name
        assert rows[name][5] == (', '.join(runtime) or 'no'), name


def shown_value(cell):
    """Return the value a default or bound cell of the parameter page shows."""
    try:
        return json.loads(cell)
    except ValueError:
        return ast.literal_eval(cell)


@pytest.mark.timeout(BUILD_SECONDS + 60)
def test_every_topic_is_on_the_topic_page(site):
    text = page_text(site, 'reference/topics')
    codes = code_cells(site, 'reference/topics')
    rows = table_rows(site, 'reference/topics', until='id="foxglove-channels"')
    for row in TOPICS:
        assert row.name in codes, row.name
        assert row.msg_type in text and row.meaning in text, row.name
        _, msg_type, profile, publishers, subscribers, meaning = rows[row.name]
        assert (msg_type, meaning) == (row.msg_type, row.meaning), row.name
        assert profile.startswith(row.qos + ': '), row.name
        writer = getattr(qos, row.qos)
        assert writer.reliability.name.lower() in profile, row.name
        assert writer.durability.name.lower() in profile, row.name
        assert f'keep_last {writer.depth}' in profile or 'keep_all' in profile, row.name
        assert publishers == ', '.join(row.publishers), row.name
        assert subscribers == ', '.join(row.subscribers), row.name
    for channel in CHANNELS:
        assert channel in codes, channel


@pytest.mark.timeout(BUILD_SECONDS + 60)
def test_every_public_core_name_has_an_api_entry(site):
    ids = set()
    for page in (site / 'reference' / 'api').rglob('index.html'):
        ids.update(re.findall(r'id="(pnac_ros\.core\.[\w.]+)"', page.read_text()))
    for name in CORE_NAMES:
        assert any(i.endswith('.' + name) for i in ids), name


def topic_literals(source, filename='<source>'):
    """Return the topic names written as string literals in `source`, made absolute."""
    found = set()
    for node in ast.walk(ast.parse(source, filename)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and TOPIC_LITERAL.fullmatch(node.value):
            found.add(node.value if node.value.startswith('/') else '/' + node.value)
    return found


def test_the_literal_scan_finds_topics():
    assert topic_literals("a = 'pnac/bogus'\nb = ('/clock', '/pnac/', 'x/pnac/y')\n"
                          "c = 'the /pnac/step topic'\n") == {'/pnac/bogus', '/clock'}


def test_every_topic_literal_of_the_package_is_in_the_topic_table():
    names = {row.name for row in TOPICS}
    seen, missing = set(), []
    for path in sorted((ROOT / 'pnac_ros').rglob('*.py')):
        allowed = names | (set(CHANNELS) if path == FOXGLOVE else set())
        for name in topic_literals(path.read_text(), str(path)):
            seen.add(name)
            if name not in allowed:
                missing.append(f'{path.relative_to(ROOT)}: {name}')
    assert not missing, 'topics missing from pnac_ros/wire/topics.py: ' + ', '.join(missing)
    assert {'/pnac/step', '/pnac/gains', '/pnac/matched', '/clock'} <= seen


def test_the_topic_table_is_consistent():
    assert len({row.name for row in TOPICS}) == len(TOPICS)
    for row in TOPICS:
        assert row.name.startswith('/') and row.publishers and row.subscribers, row
        assert isinstance(getattr(qos, row.qos), QoSProfile), row.qos
        assert message_class(row.msg_type).__name__ == row.msg_type.split('/')[-1]
        assert topic(row.name) is row and topic(row.name.lstrip('/')) is row
    assert TOPIC_TYPES == {row.name: row.msg_type for row in TOPICS
                           if row.msg_type != FLOAT64_MULTI_ARRAY}
    with pytest.raises(KeyError):
        topic('/pnac/no_such_topic')


def test_the_architecture_page_describes_every_topic():
    # Its table of the graph's topics is written by hand (rates, tags, start-up rules):
    # it must name exactly the topics of the wire contract.
    text = (DOCS / 'architecture.md').read_text()
    section = text[text.index('## The ROS 2 graph'):]
    listed = re.findall(r'^\| `(/[a-z_/]+)` \|', section, re.MULTILINE)
    assert len(listed) == len(set(listed)), listed
    assert set(listed) == {row.name for row in TOPICS}, set(listed) ^ {r.name for r in TOPICS}


def reference_hook():
    """Return the module docs/hooks/reference.py (the generator of the reference pages)."""
    spec = importlib.util.spec_from_file_location('reference_hook',
                                                  DOCS / 'hooks' / 'reference.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_import_goes_against_the_layers():
    hook = reference_hook()
    found = hook._imports()
    assert set(found) - {'pnac_ros'} == set(hook.LAYERS), set(found) ^ set(hook.LAYERS)
    against = {p: hook._against(p, own - {p}) for p, (own, _, _) in found.items()}
    assert not any(against.values()), against
    # The wire contract names core types for the checker only: seen, not held against it.
    assert 'core' in found['wire'][2] and 'core' not in found['wire'][0]


def test_the_import_scan_tells_checker_only_imports_apart():
    hook = reference_hook()
    tree = ast.parse('from typing import TYPE_CHECKING\nimport pnac_ros.core\n'
                     'if TYPE_CHECKING:\n    from pnac_ros.nodes import x\n')
    marked = hook._checker_only(tree)
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    assert [id(n) in marked for n in imports] == [False, False, True]
    assert hook._against('wire', {'config'}) == ['config']


def test_readme_is_a_front_page():
    lines = (ROOT / 'README.md').read_text().splitlines()
    assert len(lines) <= 150, len(lines)
    text = '\n'.join(lines)
    assert 'make test' in text and 'make demo' in text
    assert 'docs/figures/ubot_gain_trace.png' in text


def markdown_links(path):
    """Return the link targets of Markdown file `path`, outside code blocks and spans."""
    text = re.sub(r'```.*?```', '', path.read_text(), flags=re.DOTALL)
    text = re.sub(r'`[^`\n]*`', '', text)
    return LINK.findall(text)


def sources():
    return [ROOT / 'README.md'] + sorted(p for p in DOCS.rglob('*.md')
                                         if 'hooks' not in p.parts)


def built_page(site, target):
    """Return the built HTML file of docs page `target` (a path under docs/), or None."""
    rel = target.relative_to(DOCS).with_suffix('')
    page = site / (rel.parent if rel.name == 'index' else rel) / 'index.html'
    return page if page.is_file() else None


@pytest.mark.timeout(BUILD_SECONDS + 60)
def test_every_relative_link_resolves(site):
    broken, checked = [], 0
    for source in sources():
        for link in markdown_links(source):
            if re.match(r'[a-z]+:', link):
                continue
            path, _, anchor = link.partition('#')
            target = (source.parent / path).resolve() if path else source
            checked += 1
            in_docs = target.is_relative_to(DOCS)
            page = built_page(site, target) if in_docs and target.suffix == '.md' else None
            if not target.exists() and page is None:
                broken.append(f'{source.relative_to(ROOT)}: {link}')
            elif anchor and page is not None and f'id="{anchor}"' not in page.read_text():
                broken.append(f'{source.relative_to(ROOT)}: {link} (no such anchor)')
    assert not broken, broken
    assert checked > 50


def test_the_guide_keeps_every_measured_command():
    guide = '\n'.join(p.read_text() for p in sources())
    for command in ('python bench/bench_peer.py --task arm', 'python bench/soak.py',
                    'python3 bench/stress_ci.py --runs 5 --loops 2 --timeout 1500',
                    'pnac experiment panda --algorithms pnac --trials 10',
                    'python bench/bench_ros.py --episodes 3 --repeat 5',
                    'pnac joint-region panda_task.yaml --points 16 --seeds 3'):
        assert command in ' '.join(guide.split()), command


def strict_copy(tmp_path, extra):
    """Write a copy of the guide with `extra` appended to its index; return its config."""
    docs = tmp_path / 'docs'
    shutil.copytree(DOCS, docs)
    with open(docs / 'index.md', 'a') as f:
        f.write('\n' + extra + '\n')
    config = yaml.safe_load((ROOT / 'mkdocs.yml').read_text())
    config['docs_dir'] = str(docs)
    config['hooks'] = [str(ROOT / h) for h in config['hooks']]
    for plugin in config['plugins']:
        if isinstance(plugin, dict) and 'mkdocstrings' in plugin:
            python = plugin['mkdocstrings']['handlers']['python']
            python['paths'] = [str(ROOT)]
            python['options']['extensions'] = [str(ROOT / e) for e in
                                               python['options']['extensions']]
    path = tmp_path / 'mkdocs.yml'
    path.write_text(yaml.safe_dump(config))
    return path


BROKEN = {      # what is appended to the index page: the warning each must give
    '[a page](no-such-page.md)': "contains a link 'no-such-page.md'",
    '[an anchor](safety.md#no-such-anchor)': "does not contain an anchor '#no-such-anchor'",
    '[a reference][pnac_ros.core.no_such_name]':
        "Could not find cross-reference target 'pnac_ros.core.no_such_name'",
}


@pytest.mark.timeout(2 * BUILD_SECONDS + 60)
def test_strict_build_fails_on_a_broken_link_anchor_and_reference(tmp_path):
    # One build holds all three: the strict build reports every warning before it stops.
    done = mkdocs_build(strict_copy(tmp_path, '\n\n'.join(BROKEN)), tmp_path / 'site')
    assert done.returncode != 0
    for extra, warning in BROKEN.items():
        assert warning in done.stdout + done.stderr, extra
