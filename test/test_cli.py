"""The `pnac` console script: `pnac toy` output, files, no-overwrite policy, errors, registry."""

import json
import os
import subprocess
import sys
import zlib

import numpy as np
from pnac_ros import cli
from pnac_ros.toy import figure1 as toy
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
X_STAR = np.array([6.0 / 101.0, 95.0 / 101.0])      # by hand, see test_toy.py


def png_chunks(path):
    """Parse a PNG file, checking its signature and every chunk CRC; returns chunk types."""
    data = open(path, 'rb').read()
    assert data[:8] == b'\x89PNG\r\n\x1a\n'
    pos, types = 8, []
    while pos < len(data):
        length = int.from_bytes(data[pos:pos + 4], 'big')
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + length]
        crc = int.from_bytes(data[pos + 8 + length:pos + 12 + length], 'big')
        assert zlib.crc32(kind + body) == crc
        types.append(kind)
        pos += 12 + length
    assert types[0] == b'IHDR' and types[-1] == b'IEND' and b'IDAT' in types
    width, height = (int.from_bytes(data[16 + 4 * i:20 + 4 * i], 'big') for i in range(2))
    assert width > 400 and height > 300
    return types


def run_json(capsys, *argv):
    assert cli.main(['toy', '--json', *argv]) == 0
    out = capsys.readouterr().out
    return json.loads(out)


@pytest.fixture(scope='module')
def reference():
    return toy.summary(toy.run_all(iterations=300), iterations=300)


def test_toy_json_matches_the_algorithms(tmp_path, capsys, reference):
    result = run_json(capsys, '--out', str(tmp_path / 'toy'), '--iterations', '300')
    for name in ('PSG', 'PNG', 'PNG-Euclid', 'x_star'):
        assert result[name] == pytest.approx(reference[name], abs=1e-12)
        assert result['f'][name] == pytest.approx(reference['f'][name], abs=1e-14)
    for name in ('PSG', 'PNG'):
        assert np.linalg.norm(np.array(result[name]) - X_STAR) < 1e-9
    assert np.linalg.norm(np.array(result['PNG-Euclid']) - X_STAR) > 0.08
    assert result['out'] == str(tmp_path / 'toy') and result['iterations'] == 300
    png_chunks(result['figure'])
    saved = json.loads(open(tmp_path / 'toy' / 'toy.json').read())
    assert saved['PNG'] == result['PNG'] and saved['f'] == result['f']


def test_table_output(tmp_path, capsys):
    assert cli.main(['toy', '--out', str(tmp_path), '--iterations', '50']) == 0
    out = capsys.readouterr().out
    for word in ('algorithm', 'PSG', 'PNG', 'PNG-Euclid', 'x*', 'toy.png'):
        assert word in out
    assert (tmp_path / 'toy.png').is_file() and (tmp_path / 'toy.json').is_file()


def test_existing_results_go_to_a_fresh_sibling(tmp_path, capsys):
    out = tmp_path / 'toy'
    first = run_json(capsys, '--out', str(out), '--iterations', '20')
    before = (out / 'toy.png').read_bytes(), (out / 'toy.json').read_bytes()
    second = run_json(capsys, '--out', str(out), '--iterations', '20', '--step', '0.05')
    third = run_json(capsys, '--out', str(out), '--iterations', '20')
    assert first['out'] == str(out)
    assert second['out'] == str(tmp_path / 'toy_1') and third['out'] == str(tmp_path / 'toy_2')
    assert ((out / 'toy.png').read_bytes(), (out / 'toy.json').read_bytes()) == before
    assert json.loads((tmp_path / 'toy_1' / 'toy.json').read_text())['step'] == 0.05


def test_if_exists_fail_stops_cleanly(tmp_path, capsys):
    (tmp_path / 'toy.png').write_bytes(b'old')
    assert cli.main(['toy', '--out', str(tmp_path), '--if-exists', 'fail']) == 1
    err = capsys.readouterr().err
    assert 'already holds toy.png' in err and 'Traceback' not in err
    assert (tmp_path / 'toy.png').read_bytes() == b'old'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['toy.png']
    assert not (tmp_path.parent / f'{tmp_path.name}_1').exists()


def test_an_unrelated_existing_directory_is_used(tmp_path, capsys):
    (tmp_path / 'notes.txt').write_text('keep')
    assert run_json(capsys, '--out', str(tmp_path), '--iterations', '5')['out'] == str(tmp_path)
    assert (tmp_path / 'notes.txt').read_text() == 'keep'


@pytest.mark.parametrize('argv, code, message', [
    (['toy', '--start', '0.9', '0.9'], 1, 'outside the feasible set'),
    (['toy', '--iterations', '0'], 2, 'must be >= 1'),
    (['toy', '--step', 'nan'], 2, 'finite number > 0'),
    (['toy', '--bogus'], 2, 'unrecognized arguments'),
    (['nope'], 2, 'invalid choice'),
])
def test_user_errors(tmp_path, capsys, argv, code, message):
    assert cli.main([*argv, '--out', str(tmp_path / 'o')] if argv[0] == 'toy' else argv) == code
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err
    assert not (tmp_path / 'o').exists()


def test_out_is_a_file(tmp_path, capsys):
    (tmp_path / 'f').write_text('x')
    assert cli.main(['toy', '--out', str(tmp_path / 'f')]) == 1
    assert 'not a directory' in capsys.readouterr().err


def test_no_command_and_help(capsys):
    assert cli.main([]) == 2
    assert 'toy' in capsys.readouterr().err
    assert cli.main(['--help']) == 0
    assert 'toy' in capsys.readouterr().out


def test_a_registered_command_plugs_in(tmp_path, monkeypatch, capsys):
    (tmp_path / 'fake_command.py').write_text(
        'def add_arguments(parser):\n    parser.add_argument("--n", type=int, default=1)\n'
        'def run_command(args):\n    print("ran", args.n)\n    return 3\n')
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(cli, 'COMMANDS', list(cli.COMMANDS))
    cli.register(cli.Command('fake', 'fake_command', 'a test command'))
    cli.register(cli.Command('broken', 'no_such_module_here', 'cannot import'))
    assert cli.main(['fake', '--n', '4']) == 3
    assert capsys.readouterr().out == 'ran 4\n'
    assert cli.main(['toy', '--help']) == 0           # other commands are unaffected
    capsys.readouterr()
    assert cli.main(['broken', '--anything']) == 1
    err = capsys.readouterr().err
    assert 'unavailable' in err and 'no_such_module_here' in err and 'Traceback' not in err


def test_console_script_stdout_is_pure_json(tmp_path):
    """A real process: nothing but the JSON object reaches file descriptor 1."""
    env = dict(os.environ, PYTHONPATH=REPO)
    proc = subprocess.run([sys.executable, '-m', 'pnac_ros.cli', 'toy', '--json', '--out',
                           str(tmp_path), '--iterations', '100'], capture_output=True,
                          text=True, env=env, cwd=str(tmp_path), timeout=60)
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert set(toy.ALGORITHMS) <= set(result) and proc.stdout.count('\n') == 1
