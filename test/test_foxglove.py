"""The Foxglove view at the protocol level: a WebSocket client subscribes and decodes."""

import json
import struct
import threading

from graph_helpers import CONFIG, graph_nodes, GraphContext, Spinner
from pnac_ros.config.regions import load_safe_region
from pnac_ros.live.foxglove_bridge import CHANNELS, FoxgloveBridge
import pytest
from websockets.sync.client import connect

EPISODES = 3


class Client:
    """A Foxglove WebSocket client: subscribes to every advertised channel, decodes JSON."""

    def __init__(self, port):
        self.channels, self.messages, self.ops = {}, {}, []
        self.connected, self.ws = threading.Event(), None
        self.thread = threading.Thread(target=self._run, args=(port,), daemon=True)
        self.thread.start()
        assert self.connected.wait(10), 'no WebSocket connection within 10 s'

    def _run(self, port):
        try:
            with connect(f'ws://127.0.0.1:{port}',
                         subprotocols=['foxglove.sdk.v1', 'foxglove.websocket.v1']) as ws:
                self.ws = ws
                self.connected.set()
                self._receive(ws)
        except Exception:                       # noqa: B902 - the connection was closed
            pass

    def _receive(self, ws):
        try:
            for frame in ws:
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                elif frame[0] == 1:             # message data: op, sub id, log time, payload
                    sub, _ = struct.unpack_from('<IQ', frame, 1)
                    topic = self.channels[sub]['topic']
                    self.messages.setdefault(topic, []).append(json.loads(frame[13:]))
        except Exception:                       # noqa: B902 - the connection was closed
            pass

    def _on_text(self, op):
        self.ops.append(op['op'])
        if op['op'] == 'advertise':
            subs = []
            for ch in op['channels']:
                self.channels[ch['id']] = ch
                subs.append({'id': ch['id'], 'channelId': ch['id']})
            self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def close(self):
        if self.ws is not None:
            self.ws.close()
        self.thread.join(5)
        assert not self.thread.is_alive(), 'the client thread did not stop'


@pytest.mark.timeout(120)
def test_a_websocket_client_receives_the_run_as_it_happens(ros_domain):
    region, theta0 = load_safe_region('ubot_safe_region.yaml')
    overrides = {'simulator': {'episodes': EPISODES,
                               'wait_for_nodes': ['controller', 'learner', 'probe']},
                 'learner': {'update_episodes': 1}}
    with GraphContext(ros_domain, CONFIG / 'ubot.yaml') as context:
        bridge = FoxgloveBridge(region, port=0, period=0.2, context=context)
        client = Client(bridge.port)
        spinner = Spinner(context, [bridge])
        try:
            spinner.wait_for(lambda: len(client.channels) == len(CHANNELS) and
                             '/pnac/safe_region' in client.messages, 20, 'the subscriptions')
            probe, controller, learner, sim = nodes = graph_nodes(context, overrides)
            for node in nodes:              # started once the client listens
                spinner.nodes.append(node)
                spinner.executor.add_node(node)
            spinner.wait_for(lambda: sim.exit_code is not None, 90, 'the run')
            spinner.wait_for(lambda: len(client.messages.get('/pnac/returns', [])) == EPISODES
                             and len(client.messages.get('/pnac/gains', [])) == EPISODES + 1,
                             20, 'every return and gains message')
            spinner.wait_for(lambda: '/diagnostics' in client.messages, 20, 'diagnostics')
        finally:
            client.close()
            spinner.close()                 # destroys the bridge (its server) too
    assert sorted(ch['topic'] for ch in client.channels.values()) == sorted(CHANNELS)
    assert all(ch['encoding'] == 'json' and ch['schemaEncoding'] == 'jsonschema'
               for ch in client.channels.values())
    got = client.messages
    assert [m['return'] for m in got['/pnac/returns']] == pytest.approx(sim.returns)
    assert [m['episode'] for m in got['/pnac/returns']] == list(range(EPISODES))
    assert [m['values'] for m in got['/pnac/gains']] == [v for _, v in probe.gains]
    assert got['/pnac/gains'][0]['gains'] == dict(zip(region.gain_names, theta0.tolist()))
    assert got['/pnac/gains'][0]['tag'].startswith('gains episode=0 seq=')
    margins = got['/pnac/margins'][-1]
    assert margins['inside'] and len(margins['rows']) == len(region.b)
    assert margins['min_margin'] == pytest.approx(min(r['margin'] for r in margins['rows']))
    assert got['/pnac/safe_region'][0]['labels'] == region.row_labels
    assert got['/pnac/safe_region'][0]['A'] == region.A.tolist()
    names = {s['name'] for m in got['/diagnostics'] for s in m['status']}
    assert any('controller' in n for n in names), names


def test_the_shipped_layout_reads_only_channels_the_bridge_serves():
    from pathlib import Path
    layout = json.loads((Path(__file__).resolve().parents[1] / 'docs' / 'foxglove' /
                         'pnac_layout.json').read_text())
    paths = [p['value'] for c in layout['configById'].values() for p in c.get('paths', [])]
    paths += [c['topicPath'] for c in layout['configById'].values() if 'topicPath' in c]
    assert len(paths) == 9
    for path in paths:
        topic, _, field = path.partition('.')
        assert topic in CHANNELS, path
        if field:                       # the first field exists in the channel's schema
            assert field.split('[')[0].split('.')[0] in CHANNELS[topic]['properties'], path

    def panels(node):
        return [node] if isinstance(node, str) else panels(node['first']) + panels(
            node['second'])
    assert sorted(panels(layout['layout'])) == sorted(layout['configById'])
