"""When a recorder takes state: recording/hold.py, without DDS (the node gives the counts)."""

from hover_afsmc.recording.hold import StateHold


def test_state_waits_for_the_other_topics_publishers_then_goes_once():
    hold = StateHold(start=0.0, patience=5.0)
    cmd, ref = '/afsmc/rotor_command', '/afsmc/reference'
    # No controller yet: the command is always published, so state waits for one.
    assert hold.poll(0.1, {cmd: 0, ref: 0}, {cmd: 0, ref: 0}) == (False, None)
    waiting = hold.poll(1.5, {cmd: 0, ref: 0}, {cmd: 0, ref: 1})
    assert not waiting.go and f'{cmd} (0 of 1' in waiting.say and f'{ref} (0 of 1' in waiting.say
    assert hold.poll(1.6, {cmd: 0, ref: 0}, {cmd: 0, ref: 1}).say is None   # every 5 s
    # The controller is matched, the reference generator seen but not matched: still wait.
    assert not hold.poll(2.0, {cmd: 1, ref: 0}, {cmd: 1, ref: 1}).go
    assert hold.poll(2.1, {cmd: 1, ref: 1}, {cmd: 1, ref: 1}).go
    assert not hold.poll(2.2, {cmd: 1, ref: 1}, {cmd: 1, ref: 1}).go    # once


def test_a_publisher_that_never_matches_holds_state_only_for_the_patience():
    hold = StateHold(start=0.0, patience=5.0)
    ref = '/afsmc/reference'
    assert not hold.poll(4.9, {ref: 0}, {ref: 1}).go
    assert hold.poll(5.1, {ref: 0}, {ref: 1}).go
    # The loop's own topics are waited for whatever the patience.
    late = StateHold(start=0.0, patience=5.0)
    assert not late.poll(60.0, {'/afsmc/fault_status': 0}, {'/afsmc/fault_status': 0}).go
    assert StateHold(start=0.0).poll(0.0, {}, {}).go        # state alone: at once
