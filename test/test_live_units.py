"""The live view's pure parts, without DDS: channels, decimation, the start gate, services."""

import threading

import pytest
from rcl_interfaces.msg import Parameter, ParameterValue
from rcl_interfaces.msg import SetParametersResult
from rcl_interfaces.srv import SetParameters
from rclpy.serialization import deserialize_message, serialize_message
from std_srvs.srv import Trigger

from hover_afsmc.core.faults import FaultModel, parse_fault
from hover_afsmc.interfaces import LOOP_TOPIC_TYPES, RECORDED_TOPICS
from hover_afsmc.live.services import CallRelay, decode_request, encode_response
from hover_afsmc.live.services import loop_services, service_definitions, ServiceCallError
from hover_afsmc.live.topics import check_namespaces, Decimator, DEFAULT_RATES, GATED
from hover_afsmc.live.topics import live_topics, LoopGate, plant_started, queue_depth
from hover_afsmc.recording.msgdefs import message_definition
from hover_afsmc.ros import diagnostics


def test_every_recorded_topic_of_every_loop_is_a_channel_typed_as_in_the_bag():
    topics = live_topics(['/afsmc', '/lqr'])
    assert [t.topic for t in topics] == [f'{ns}/{name}' for ns in ('/afsmc', '/lqr')
                                         for name in RECORDED_TOPICS]
    for t in topics:
        assert t.type_name == LOOP_TOPIC_TYPES[t.name]
        assert t.gated == (t.name != 'fault_status')
    assert set(DEFAULT_RATES) == set(RECORDED_TOPICS)
    # The plant counts readers of these before its first step: a viewer waits for it.
    assert {'state', 'clock'} <= GATED


@pytest.mark.parametrize('given, expect', [
    (['/afsmc', '/lqr'], ['/afsmc', '/lqr']),
    (['/afsmc/'], ['/afsmc']),
    (['/a/b_1'], ['/a/b_1']),
])
def test_namespaces_are_absolute_ros_namespaces(given, expect):
    assert check_namespaces(given) == expect


@pytest.mark.parametrize('given, needle', [
    ([], 'at least one'), ([''], 'at least one'), (['afsmc'], 'absolute'),
    (['/1x'], 'absolute'), (['/a b'], 'absolute'), (['/afsmc', '/afsmc/'], 'twice'),
])
def test_bad_namespaces_are_named(given, needle):
    with pytest.raises(ValueError, match=needle):
        check_namespaces(given)


def test_decimation_passes_one_stamp_per_cell_of_plant_time():
    d = Decimator(50.0)                              # cells of 20 ms
    ms = 1_000_000
    passed = [k for k in range(200) if d.accept(k * ms)]
    assert passed == list(range(0, 200, 20))
    # Messages skipped in between (a reader queue that overflowed) move nothing.
    d = Decimator(50.0)
    assert [k for k in (3, 7, 19, 25, 26, 61, 62) if d.accept(k * ms)] == [3, 25, 61]


def test_decimation_at_rate_zero_passes_all_but_repeats_and_restarts_after_a_new_run():
    d = Decimator(0.0)
    assert [d.accept(s) for s in (5, 6, 6, 7)] == [True, True, False, True]
    d = Decimator(10.0)
    assert d.accept(950_000_000) and not d.accept(990_000_000)
    assert d.accept(1_000_000_000)
    assert d.accept(3_000_000)                     # stamps went back: a new lockstep run
    d.set_rate(0.0)
    assert d.accept(4_000_000)
    with pytest.raises(ValueError, match='rate must be >= 0'):
        d.set_rate(-1.0)


def test_queue_depth_keeps_the_view_batched():
    assert queue_depth(50.0, 0.01) == 5              # a wake-up per 10 ms: the newest few
    assert queue_depth(0.0, 0.01) == 25              # every message: two wake-ups' worth
    assert queue_depth(100.0, 0.01) == 25
    assert queue_depth(50.0, 0.02) == 45


def _status(started, mode='lockstep'):
    faults = FaultModel()
    return diagnostics.fault_status(0, faults.status(), started=started,
                                    watchdog_active=False, watchdog_timeout=0.05, step=0,
                                    dt=0.001, mode=mode, time_origin_ns=0)


def test_plant_started_reads_the_plants_own_fault_status():
    assert plant_started(_status(False)) is False
    assert plant_started(_status(True)) is True
    assert plant_started(_status(True, 'realtime')) is True
    faults = FaultModel()
    faults.schedule(parse_fault({'actuator': 2, 'mode': 'lock_in_place', 'stuck_at': 0.3}))
    msg = diagnostics.fault_status(0, faults.status(), started=True, watchdog_active=True,
                                   watchdog_timeout=0.05, step=9, dt=0.001, mode='realtime',
                                   time_origin_ns=5)
    assert plant_started(msg) is True
    msg.status = msg.status[:4]
    assert plant_started(msg) is None               # no watchdog: not a plant's status


def _look(gate, gids):
    """Two looks at the graph that see the same publishers (a change counts then)."""
    first = gate.on_publishers(gids)
    return gate.on_publishers(gids) or first


def test_the_gate_opens_after_the_start_and_closes_when_the_plant_changes():
    gate = LoopGate()
    assert not gate.open
    plant, other = frozenset({b'p'}), frozenset({b'q'})
    _look(gate, plant)
    gate.on_status(False)
    assert not gate.open
    gate.on_status(None)                            # not a plant's status: no change
    gate.on_status(True)
    assert gate.open
    assert _look(gate, plant) is False and gate.open
    assert _look(gate, frozenset()) is True and not gate.open   # the plant exited
    gate.on_status(True)                            # a late status of the old plant
    assert not gate.open                            # nobody publishes state
    assert _look(gate, other) is False and not gate.open
    gate.on_status(True)
    assert gate.open
    assert _look(gate, other | plant) is True and not gate.open


def test_a_single_look_that_misses_the_plant_changes_nothing():
    gate = LoopGate()
    plant = frozenset({b'p'})
    _look(gate, plant)
    gate.on_status(True)
    assert gate.on_publishers(frozenset()) is False and gate.open
    assert gate.on_publishers(plant) is False and gate.open
    assert gate.on_publishers(frozenset()) is False and gate.open
    assert gate.on_publishers(frozenset()) is True and not gate.open


def test_the_gate_trusts_a_status_seen_before_its_first_look():
    gate = LoopGate()
    gate.on_status(True)                            # a viewer started beside a running loop
    gate.on_publishers(frozenset({b'p'}))
    assert gate.open


def test_service_schemas_are_the_srv_halves_with_their_definitions():
    request, response = service_definitions('rcl_interfaces/srv/SetParameters')
    assert request.startswith('# A list of parameters to set.\nParameter[] parameters\n')
    assert '\nMSG: rcl_interfaces/Parameter\n' in request
    assert '\nMSG: rcl_interfaces/ParameterValue\n' in request
    assert '---' not in request
    assert response.startswith('# Indicates whether')
    assert response.split('MSG: rcl_interfaces/SetParametersResult\n')[1] == \
        message_definition('rcl_interfaces/msg/SetParametersResult')
    request, response = service_definitions('std_srvs/srv/Trigger')
    assert request == ''
    assert response.startswith('bool success')


def test_every_loop_offers_its_plants_two_services():
    services = loop_services(['/afsmc', '/lqr'])
    assert [(s.name, s.srv_type) for s in services] == [
        ('/afsmc/plant_sim/inject_fault', 'rcl_interfaces/srv/SetParameters'),
        ('/afsmc/plant_sim/clear_faults', 'std_srvs/srv/Trigger'),
        ('/lqr/plant_sim/inject_fault', 'rcl_interfaces/srv/SetParameters'),
        ('/lqr/plant_sim/clear_faults', 'std_srvs/srv/Trigger')]
    assert services[0].srv_class() is SetParameters
    assert services[0].request_schema_name == 'rcl_interfaces/srv/SetParameters_Request'
    assert services[1].response_schema_name == 'std_srvs/srv/Trigger_Response'


def test_a_request_decodes_and_an_answer_encodes_as_cdr():
    request = SetParameters.Request(parameters=[
        Parameter(name='actuator', value=ParameterValue(type=2, integer_value=2))])
    got = decode_request(SetParameters, serialize_message(request), 'cdr')
    assert got == request
    answer = SetParameters.Response(results=[SetParametersResult(successful=False,
                                                                 reason='refused')])
    assert deserialize_message(encode_response(answer), SetParameters.Response) == answer
    # Trigger has no fields: any payload is the one request there is.
    assert decode_request(Trigger, b'', 'cdr') == Trigger.Request()


@pytest.mark.parametrize('payload', [b'', b'bad', b'\x00\x01\x00\x00',
                                     b'\x00\x01\x00\x00\xff\xff\xff\x7f\x01',
                                     bytes(range(256)) * 4])
def test_bytes_that_do_not_decode_are_refused_here(payload):
    with pytest.raises(ServiceCallError, match='malformed request'):
        decode_request(SetParameters, payload, 'cdr')


def test_another_encoding_is_refused():
    with pytest.raises(ServiceCallError, match="encoding must be 'cdr'"):
        decode_request(SetParameters, b'{}', 'json')


def test_the_relay_hands_a_call_to_the_executor_thread_and_back():
    relay = CallRelay(timeout=10.0)
    service = loop_services(['/afsmc'])[1]
    answers = []
    caller = threading.Thread(target=lambda: answers.append(
        relay.forward(service, Trigger.Request())))
    caller.start()
    taken = []
    for _ in range(200):
        taken = relay.take()
        if taken:
            break
        threading.Event().wait(0.01)
    (svc, request, future), = taken
    assert svc is service and request == Trigger.Request()
    future.set_result(Trigger.Response(success=True, message='ok'))
    caller.join(5)
    assert answers == [Trigger.Response(success=True, message='ok')]
    assert relay.take() == []


def test_a_call_without_an_answer_times_out_with_the_service_named():
    relay = CallRelay(timeout=0.05)
    service = loop_services(['/lqr'])[0]
    with pytest.raises(ServiceCallError, match='no answer from /lqr/plant_sim/inject_fault'):
        relay.forward(service, SetParameters.Request())


def test_every_parameter_of_the_view_has_a_description_and_numbers_a_range():
    from hover_afsmc.nodes.live_view import LIVE_PARAMS
    from hover_afsmc.ros.parameters import descriptor
    names = [p.name for p in LIVE_PARAMS]
    assert len(names) == len(set(names))
    assert {f'{t}_rate' for t in RECORDED_TOPICS} <= set(names)
    for p in LIVE_PARAMS:
        assert descriptor(p).description, p.name
        if isinstance(p.default, (int, float)) and not isinstance(p.default, bool):
            assert p.range is not None and p.range.low <= p.default <= p.range.high, p.name
    defaults = {p.name: p.default for p in LIVE_PARAMS}
    assert defaults['host'] == '127.0.0.1' and defaults['port'] == 8765
    assert defaults['namespaces'] == ['/afsmc', '/lqr']
