"""The shipped Foxglove layout: every topic, field and service it names exists.

``config/foxglove/hover_afsmc.json`` is a layout as Foxglove exports and imports it
(``configById`` and a ``layout`` tree).  Each message path of its panels is evaluated, as
Foxglove's message path syntax reads it (``.field``, ``[i]``, ``[:]``,
``{field=="value"}``), on the messages of bags recorded by ``run_experiment`` in realtime
(where ``loop_stats`` exists too), one loop at a time: the same layout opens a recorded bag
and the live view.
"""

import json
import re
import subprocess
import sys

import pytest
from rcl_interfaces.msg import Parameter, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message

from hover_afsmc.core.config import config_dir
from hover_afsmc.live.services import loop_services
from hover_afsmc.recording.bag import bag_topics, read_raw
from hover_afsmc.recording.msgdefs import message_class
from hover_afsmc.testing.probe import fresh_domain

pytestmark = [pytest.mark.graph, pytest.mark.realtime]

LAYOUT = config_dir() / 'foxglove' / 'hover_afsmc.json'
#: Message path segments: .name, [i], [:], {field==value}.
_SEGMENT = re.compile(r'\.([A-Za-z_]\w*)|\[(\d+|:)\]|\{(\w+)==("(?:[^"\\]|\\.)*"|[-\w.]+)\}')


def parse_path(path):
    """Split a Foxglove message path into its topic and segments."""
    topic, dot, rest = path.partition('.')
    segments, pos = [], 0
    rest = dot + rest
    while pos < len(rest):
        m = _SEGMENT.match(rest, pos)
        assert m, f'{path}: cannot read the message path at {rest[pos:]!r}'
        field, index, key, value = m.groups()
        if field:
            segments.append(('field', field))
        elif index:
            segments.append(('all', None) if index == ':' else ('index', int(index)))
        else:
            segments.append(('filter', (key, json.loads(value) if value.startswith('"')
                                        else float(value))))
        pos = m.end()
    return topic, segments


def evaluate(msg, segments):
    """Return the values a message path selects in ``msg`` (a list, maybe empty)."""
    values = [msg]
    for kind, arg in segments:
        out = []
        for v in values:
            if kind == 'field':
                assert arg in v.get_fields_and_field_types(), f'no field {arg!r} in {type(v)}'
                out.append(getattr(v, arg))
            elif kind == 'index':
                if arg < len(v):
                    out.append(v[arg])
            elif kind == 'all':
                out.extend(v)
            else:
                key, want = arg
                got = getattr(v, key)
                if got == want or (isinstance(want, float) and float(got) == want):
                    out.append(v)
        values = out
    return values


def _walk(tree):
    """Panel ids of a layout tree (a panel id or {first, second, ...})."""
    if isinstance(tree, str):
        return [tree]
    return _walk(tree['first']) + _walk(tree['second'])


def _panels(layout):
    """Every panel id placed in the layout, tabs opened."""
    placed = []
    for pid in _walk(layout['layout']):
        placed.append(pid)
        if pid.startswith('Tab!'):
            for tab in layout['configById'][pid]['tabs']:
                placed += _walk(tab['layout'])
    return placed


def _paths(layout):
    """(panel id, message path) of every series of every panel."""
    out = []
    for pid, config in layout['configById'].items():
        for series in config.get('paths', []):
            out.append((pid, series['value']))
    return out


@pytest.fixture(scope='module')
def layout():
    return json.loads(LAYOUT.read_text())


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Each loop, realtime, 3 s: {topic: [messages]} over the two bags.

    One loop at a time: two realtime loops with their recorders need more than two cores
    (docs/performance.md), and a starved recorder may lose a topic it subscribed to.
    """
    out = tmp_path_factory.mktemp('layout') / 'run'
    from hover_afsmc.graph.processes import ros_env
    messages, types = {}, {}
    for controller in ('afsmc', 'lqr'):
        domain = fresh_domain()
        r = subprocess.run([sys.executable, '-m', 'hover_afsmc.cli.run_experiment',
                            '--scenario', 'loe_u2', '--controller', controller, '--mode',
                            'realtime', '--duration', '3', '--out', str(out), '--quiet',
                            '--domain-id', str(domain)],
                           capture_output=True, text=True, timeout=300, env=ros_env(domain))
        assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
        bag = out / f'loe_u2_{controller}'
        types.update({t: ty for t, (ty, _) in bag_topics(bag).items()})
        for topic, type_name, _, data in read_raw(bag):
            messages.setdefault(topic, []).append(
                deserialize_message(data, message_class(type_name)))
    return messages, types


def test_the_layout_places_every_panel_it_configures(layout):
    placed = _panels(layout)
    assert sorted(placed) == sorted(layout['configById'])
    assert len(placed) == len(set(placed))
    tabs = layout['configById'][layout['layout']]['tabs']
    assert [t['title'] for t in tabs] == ['AFSMC', 'LQR']


def test_the_layout_shows_what_the_loop_is_watched_for(layout):
    paths = [p for _, p in _paths(layout)]
    for ns in ('/afsmc', '/lqr'):
        for i in range(3):                              # roll, pitch, yaw and references
            assert f'{ns}/state.position[{i}]' in paths
            assert f'{ns}/reference.position[{i}]' in paths
        for i in range(4):                              # commanded and applied rotor forces
            assert f'{ns}/rotor_command.effort[{i}]' in paths
            assert f'{ns}/applied_thrust.effort[{i}]' in paths
        rendered = {c.get('topicToRender') for c in layout['configById'].values()}
        assert {f'{ns}/fault_status', f'{ns}/loop_stats'} <= rendered


def test_every_message_path_of_the_layout_exists_in_a_recorded_bag(layout, recorded):
    messages, _ = recorded
    for pid, path in _paths(layout):
        topic, segments = parse_path(path)
        assert topic in messages, (pid, path, sorted(messages))
        hits = [evaluate(m, segments) for m in messages[topic]]
        assert any(hits), (pid, path)
        if pid.startswith('Plot!'):
            # A plotted series is one number in every message.
            assert all(len(h) == 1 and isinstance(h[0], float) for h in hits), (pid, path)
        for series in layout['configById'][pid]['paths']:
            if series['value'] == path:
                assert series['timestampMethod'] == 'headerStamp'
                assert all(hasattr(m, 'header') for m in messages[topic][:1])


def test_every_diagnostic_panel_names_a_recorded_topic_and_status(layout, recorded):
    messages, types = recorded
    for pid, config in layout['configById'].items():
        topic = config.get('topicToRender')
        if topic is None:
            continue
        assert types.get(topic) == 'diagnostic_msgs/msg/DiagnosticArray', (pid, topic)
        if 'selectedName' in config:
            names = {(s.hardware_id, s.name) for m in messages[topic] for s in m.status}
            assert (config['selectedHardwareId'], config['selectedName']) in names, pid


def test_the_service_panels_call_the_views_services_with_valid_requests(layout):
    services = {s.name: s for s in loop_services(['/afsmc', '/lqr'])}
    called = set()
    for pid, config in layout['configById'].items():
        if not pid.startswith('CallService!'):
            continue
        service = services[config['serviceName']]
        called.add(service.name)
        payload = json.loads(config['requestPayload'])
        request_class = service.srv_class().Request
        if service.srv_type == 'rcl_interfaces/srv/SetParameters':
            request = SetParameters.Request(parameters=[
                Parameter(name=p['name'], value=ParameterValue(**p['value']))
                for p in payload['parameters']])
            assert {p.name for p in request.parameters} == {'actuator', 'mode',
                                                            'effectiveness'}
        else:
            assert payload == {} and not request_class.get_fields_and_field_types()
    assert called == set(services)
