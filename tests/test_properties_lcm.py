"""Property: the LCM decoders take any stream of payloads (valid messages, random bytes,
truncated and oversized messages, messages with a NaN) without raising; every invalid
one is rejected and counted, every valid one accepted, and the outputs are always finite
(the last valid value held)."""
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from pydrake.systems.analysis import Simulator

from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
from drake_dcm.lcm_io.raw import RawLcmMessage
from drake_dcm.lcm_io.validation import MODES
from drake_dcm.systems.lcm.robot_command_decoder import RobotCommandDecoder
from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
from drake_dcm.systems.lcm.robot_state_decoder import RobotStateDecoder

import properties
from lcm_helpers import N, humanoid_plant, make_x

properties.load_profile()

PERIOD = 1e-3


@pytest.fixture(scope="module")
def rig():
    plant = humanoid_plant()
    return plant, JointMap(plant), RobotCommandEncoder(plant)


# (kind, a seed / the random bytes / a cut length / the position of a NaN or a bad value)
_KINDS = [
    st.tuples(st.just("valid"), st.integers(0, 1000)),
    st.tuples(st.just("random"), st.binary(max_size=400)),
    st.tuples(st.just("truncated"), st.floats(0.0, 0.999)),
    st.tuples(st.just("oversized"), st.binary(min_size=1, max_size=16)),
    st.tuples(st.just("nan"), st.floats(0.0, 0.999)),
]
payloads = st.lists(st.one_of(*_KINDS), min_size=1, max_size=8)
# commands also: a negative stiffness or damping gain
command_payloads = st.lists(st.one_of(*_KINDS, st.tuples(st.just("bad"), st.floats(0.0, 0.999))),
                            min_size=1, max_size=8)


def _stream(items, valid_bytes, nan_bytes, bad_bytes=None):
    """(bytes, valid?) per item; seq increases through the stream."""
    out = []
    for seq, (kind, arg) in enumerate(items, start=1):
        good = valid_bytes(seq, arg if kind == "valid" else 0)
        if kind == "valid":
            out.append((good, True))
        elif kind == "random":
            out.append((arg, False))
        elif kind == "truncated":
            out.append((good[:int(arg * len(good))], False))
        elif kind == "oversized":
            out.append((good + arg, False))
        elif kind == "bad":
            out.append((bad_bytes(seq, arg), False))
        else:
            out.append((nan_bytes(seq, arg), False))
    return out


def _feed(system, ctx, stream, check):
    """Each payload as a new RawLcmMessage, one decoder period apart; ``check`` after each."""
    sim = Simulator(system, ctx)
    sim.Initialize()
    for count, (data, _) in enumerate(stream, start=1):
        system.GetInputPort("lcm_message").FixValue(ctx, RawLcmMessage(count, data))
        sim.AdvanceTo(ctx.get_time() + PERIOD)
        check(count)


@given(payloads)
def test_state_decoder_rejects_and_counts_bad_payloads(rig, items):
    plant, jmap, _ = rig
    dec = RobotStateDecoder(plant, timeout=1.0)
    ctx = dec.CreateDefaultContext()

    def valid(seq, seed):
        return state_bytes(jmap, make_x(plant, seed), 1000 * seq, seq)

    def with_nan(seq, where):
        x = make_x(plant, seq)
        x[int(where * len(x))] = math.nan
        return state_bytes(jmap, x, 1000 * seq, seq)

    stream = _stream(items, valid, with_nan)
    last = [None]

    def check(count):
        data, ok = stream[count - 1]
        x = dec.GetOutputPort("plant_state").Eval(ctx)
        assert np.all(np.isfinite(x)), "the decoder put out a non-finite state"
        if ok:
            last[0] = data
            np.testing.assert_allclose(x, _decoded_state(jmap, plant, data), atol=1e-12)
        n_bad = sum(not v for _, v in stream[:count])
        counts = dec.GetOutputPort("rejection_counts").Eval(ctx)
        assert counts.sum() == n_bad, f"{n_bad} bad payloads, {counts} counted"
        assert dec.GetOutputPort("accepted_count").Eval(ctx)[0] == count - n_bad

    _feed(dec, ctx, stream, check)


def _decoded_state(jmap, plant, data):
    """The plant state a valid payload carries (decoded by a fresh decoder)."""
    dec = RobotStateDecoder(plant)
    ctx = dec.CreateDefaultContext()
    assert dec.preload(ctx, data)
    return dec.GetOutputPort("plant_state").Eval(ctx)


@given(command_payloads)
def test_command_decoder_rejects_and_counts_bad_payloads(rig, items):
    plant, jmap, enc = rig
    dec = RobotCommandDecoder(plant, timeout=1.0)
    ctx = dec.CreateDefaultContext()
    dec.GetInputPort("plant_state").FixValue(ctx, make_x(plant, 7))
    effort = np.array([plant.get_joint_actuator(i).effort_limit()
                       for i in plant.GetJointActuatorIndices()])

    def command(seq, seed, nan_at=None, negative_at=None):
        r = np.random.default_rng(seed)
        arrays = [r.normal(0, 20, N), r.normal(0, 0.5, N), r.normal(0, 1, N),
                  r.uniform(0, 300, N), r.uniform(0, 20, N)]
        mode = MODES[seed % len(MODES)]
        # (in a normal command: a damping one overrides the fields)
        if nan_at is not None:
            arrays[int(nan_at * 5)][int(nan_at * 5 * N) % N] = math.nan
            mode = MODES[0]
        if negative_at is not None:           # kp or kd
            arrays[3 + int(negative_at * 2)][int(negative_at * 2 * N) % N] = -1.0
            mode = MODES[0]
        return enc.build_bytes(*arrays, mode, 1000 * seq, seq, 0)

    stream = _stream(items, command, lambda seq, where: command(seq, seq, where),
                     lambda seq, where: command(seq, seq, negative_at=where))
    modes = []

    def check(count):
        tau = dec.GetOutputPort("actuation").Eval(ctx)
        assert np.all(np.isfinite(tau)), "the decoder put out a non-finite actuation"
        assert np.all(np.abs(tau) <= effort + 1e-9)
        n_bad = sum(not v for _, v in stream[:count])
        counts = dec.GetOutputPort("rejection_counts").Eval(ctx)
        assert counts.sum() == n_bad, f"{n_bad} bad payloads, {counts} counted"
        if stream[count - 1][1]:           # a valid command: its seed picked its mode
            modes.append(MODES[items[count - 1][1] % len(MODES)])
        if n_bad == count:          # nothing valid yet: the damping fallback, no latency
            assert dec.GetOutputPort("command_timed_out").Eval(ctx)[0] == 1.0
            assert dec.GetOutputPort("command_latency").Eval(ctx)[0] == 0.0
        else:
            assert dec.GetOutputPort("command_timed_out").Eval(ctx)[0] == 0.0
            assert dec.GetOutputPort("command_mode").Eval(ctx)[0] == modes[-1]

    _feed(dec, ctx, stream, check)
