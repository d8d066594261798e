"""``drake-dcm bench --lcm``: the LCM stacks a controller process could use, measured
between two real processes on one ``udpm://`` URL.

The controller process runs the controller side of the robot interface exactly as
``drake-dcm controller`` builds it (:func:`~drake_dcm.stations.lcm_interface.add_robot_lcm_interface`:
raw subscriber -> :class:`RobotStateDecoder` -> :class:`RobotCommandEncoder` ->
publisher, plus the status encoder), fed constant torques, with one of the stacks:

``drake``  Drake's C++ ``DrakeLcm(url)`` in the diagram; ``LcmInterfaceSystem``
           pumps its subscriptions at every simulator step.
``lcm``    python ``lcm.LCM(url)`` handled in the loop, copied into an in-process
           ``DrakeLcm("memq://")`` that the diagram uses (and back).
``udp``    LCM's UDP wire format on plain sockets read in the loop
           (:class:`UdpmSocketBus`), copied into memq the same way.

A robot process (this module, ``--robot``; always python ``lcm`` waiting on its file
descriptor, so that it measures every stack alike) sends ``robot_state_t`` whose
``utime`` is its monotonic clock, and times each ``robot_command_t`` by its
``state_utime``: state -> decode -> command -> encode -> publish -> receive.

Two tests per stack:

``ping``    the robot sends a state, waits for the command answering it, sends the next:
            round trips per second, CPU (user + system, every thread) per round trip
            of each process, and the round-trip latency.
``stream``  the robot sends states at ``--rate`` Hz for ``--duration`` s; the controller
            runs in real time at the WBC's command period (``humanoid.wbc_period``,
            8 ms), as the controller process does: CPU per simulated second and per
            state, states lost, and the latency of the commands (which wait for the
            decoder's next poll).

A third table times the two codecs on one message in process: the generated
``lcm-gen`` Python (``robot_state_t.decode`` / ``encode``) and
:mod:`drake_dcm.lcm_io.wire`.
"""
from __future__ import annotations

import argparse
import json
import os
import select
import socket
import struct
import subprocess
import sys
import time
from urllib.parse import parse_qs, urlparse

import numpy as np

from drake_dcm.config.humanoid import Humanoid
from drake_dcm.evaluation.stats import summary_stats

STACKS = ("drake", "lcm", "udp")
# s, the controller's state poll and command period: as `drake-dcm controller`'s, the
# default humanoid.wbc_period (125 Hz)
PERIOD = Humanoid().wbc_period


# --------------------------------------------------------------------------------------
# the hand-written transport (a candidate)
# --------------------------------------------------------------------------------------
_SHORT = 0x4c433032         # "LC02": a message in one datagram
_FRAGMENT = 0x4c433033      # "LC03": one fragment of a larger message
_HEAD = struct.Struct(">II")


class UdpmSocketBus:
    """LCM's ``udpm://`` transport on plain sockets, read by the caller's loop: no
    receive thread. Short (LC02) messages only; fragments (LC03) are counted in
    ``fragments`` and dropped. ``publish``, ``subscribe(channel, handler(channel,
    data))``, ``handle_timeout(ms)`` as python ``lcm``."""

    def __init__(self, url: str):
        u = urlparse(url)
        opts = {k: v[-1] for k, v in parse_qs(u.query).items()}
        self._dest = (u.hostname or "239.255.76.67", u.port or 7667)
        self._tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, int(opts.get("ttl", 0)))
        self._tx.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
        rx = self._rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2 ** 21)
        rx.bind(("", self._dest[1]))
        rx.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                      socket.inet_aton(self._dest[0]) + socket.inet_aton("0.0.0.0"))
        rx.setblocking(False)
        self._handlers = {}
        self._seq = 0
        self.fragments = 0

    def subscribe(self, channel, handler):
        self._handlers[channel.encode()] = (channel, handler)

    def publish(self, channel, data):
        self._tx.sendto(b"".join((_HEAD.pack(_SHORT, self._seq), channel.encode(), b"\0",
                                  data)), self._dest)
        self._seq = (self._seq + 1) & 0xFFFFFFFF

    def handle_timeout(self, timeout_ms):
        if timeout_ms > 0 and not select.select((self._rx,), (), (), timeout_ms * 1e-3)[0]:
            return 0
        n = 0
        while True:
            try:
                msg = self._rx.recv(65536)
            except BlockingIOError:
                return n
            n += 1
            magic = _HEAD.unpack_from(msg)[0] if len(msg) >= 8 else 0
            end = msg.find(b"\0", 8)
            if magic != _SHORT or end < 0:
                self.fragments += magic == _FRAGMENT
                continue
            sub = self._handlers.get(msg[8:end])
            if sub is not None:
                sub[1](sub[0], msg[end + 1:])


class _Bridge:
    """A network bus (python lcm or :class:`UdpmSocketBus`) <-> the diagram's memq
    DrakeLcm, drained at every pump (the loop's job in the ``lcm`` and ``udp``
    stacks)."""

    def __init__(self, net, inbound, outbound):
        from pydrake.lcm import DrakeLcm
        self.net, self.local = net, DrakeLcm("memq://")
        for ch in inbound:
            net.subscribe(ch, lambda c, d: self.local.Publish(c, d))
        for ch in outbound:
            self.local.Subscribe(ch, lambda d, ch=ch: net.publish(ch, d))

    def pump(self, timeout_ms=0):
        while self.local.HandleSubscriptions(0) > 0:
            pass
        n = self.net.handle_timeout(int(timeout_ms))
        while n > 0 and self.net.handle_timeout(0) > 0:
            pass
        while self.local.HandleSubscriptions(0) > 0:
            pass
        return n


# --------------------------------------------------------------------------------------
# the controller side
# --------------------------------------------------------------------------------------
class _Controller:
    def __init__(self, stack, url, channels):
        from pydrake.lcm import DrakeLcm
        from pydrake.systems.analysis import Simulator
        from pydrake.systems.framework import DiagramBuilder
        from pydrake.systems.primitives import ConstantVectorSource
        from drake_dcm.config.lcm import LcmConfig
        from drake_dcm.stations.hardware_station import controller_plant
        from drake_dcm.config.load import load_scenario
        from drake_dcm.stations.lcm_interface import add_robot_lcm_interface
        state_ch, command_ch, status_ch = channels
        cfg = LcmConfig(url=url, state_channel=state_ch, command_channel=command_ch,
                        status_channel=status_ch, watchdog_timeout=10.0)
        self.bridge = None
        if stack == "drake":
            lcm = DrakeLcm(url)
        else:
            import lcm as _lcm
            net = _lcm.LCM(url) if stack == "lcm" else UdpmSocketBus(url)
            self.bridge = _Bridge(net, (state_ch,), (command_ch, status_ch))
            lcm = self.bridge.local
        self.lcm = lcm
        # a tap counting the states received (by the loop or by LcmInterfaceSystem)
        self.states_in = self.states_used = 0
        lcm.Subscribe(state_ch, self._on_state)
        plant = controller_plant(load_scenario("paper_fig2"))
        b = DiagramBuilder()
        io = add_robot_lcm_interface(b, plant, lcm, cfg, period=PERIOD, n_footsteps=5)
        tau = b.AddSystem(ConstantVectorSource(np.full(plant.num_actuators(), 1.0)))
        b.Connect(tau.get_output_port(), io["joint_torques"])
        self.encoder = io["systems"]["command_encoder"]
        self.sim = Simulator(b.Build())
        self.root = self.sim.get_mutable_context()
        self.sim.Initialize()

    def wait(self, timeout_ms):
        """Block until a state arrives that the diagram has not had yet (or the timeout)."""
        t_end = time.monotonic() + timeout_ms * 1e-3
        while self.states_in == self.states_used:
            rest = int((t_end - time.monotonic()) * 1e3)
            if rest <= 0:
                return 0
            if self.bridge is not None:
                self.bridge.pump(rest)
            else:
                self.lcm.HandleSubscriptions(rest)
        self.states_used = self.states_in
        return 1

    def _on_state(self, *_):
        self.states_in += 1

    def step(self, dt):
        if self.bridge is not None:
            self.bridge.pump(0)
        # whole multiples of dt: the events at the step's end are always left to the
        # next step (an accumulated time would move them across the boundary)
        self.sim.AdvanceTo((round(self.root.get_time() / dt) + 1) * dt)
        if self.bridge is not None:
            self.bridge.pump(0)

    def answered(self):
        """(seq, state_utime) of the encoder's last command (state_utime: the third int64
        after the 8-byte fingerprint)."""
        mem = self.encoder._mem(self.encoder.GetMyContextFromRoot(self.root))
        return mem.seq, struct.unpack_from(">q", mem.data, 24)[0]


def _controller_main(args):
    """The controller process: ``ping`` answers each state as soon as it can; ``stream``
    runs in real time until the robot's DONE message."""
    channels = tuple(f"{c}_{args.tag}" for c in ("ROBOT_STATE", "ROBOT_COMMAND",
                                                  "CONTROLLER_STATUS"))
    ctl = _Controller(args.stack, args.url, channels)
    done = {"hit": False}
    if ctl.bridge is None:
        ctl.lcm.Subscribe(f"DONE_{args.tag}", lambda d: done.update(hit=True))
    else:
        ctl.bridge.net.subscribe(f"DONE_{args.tag}", lambda c, d: done.update(hit=True))
    print("ready", flush=True)
    while ctl.wait(100) == 0 and not done["hit"]:
        pass                                     # the robot's first state
    c0, w0, t0 = time.process_time(), time.monotonic(), ctl.root.get_time()
    steps = 0
    if args.mode == "ping":
        last = ctl.answered()[1]
        while not done["hit"]:
            ctl.step(PERIOD)
            steps += 1
            answered = ctl.answered()[1]
            if answered != last:
                # the publisher sends the encoder's new command at its next event
                last = answered
                ctl.step(PERIOD)
                steps += 1
                ctl.wait(200)                    # the next state
    else:
        ctl.sim.set_target_realtime_rate(1.0)
        ctl.sim.ResetStatistics()
        while not done["hit"]:
            ctl.step(0.001)
            steps += 1
    seq = ctl.answered()[0]
    print(json.dumps(dict(cpu_s=time.process_time() - c0, wall_s=time.monotonic() - w0,
                          sim_s=ctl.root.get_time() - t0, commands=int(seq), steps=steps,
                          fragments=getattr(getattr(ctl.bridge, "net", None), "fragments", 0))),
          flush=True)


# --------------------------------------------------------------------------------------
# the robot side (the load generator and the clock)
# --------------------------------------------------------------------------------------
def _robot(args, tag):
    import lcm as _lcm
    from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
    from drake_dcm.lcm_io.wire import COMMAND
    from drake_dcm.stations.hardware_station import controller_plant
    from drake_dcm.config.load import load_scenario
    jm = JointMap(controller_plant(load_scenario("paper_fig2")))
    x = jm.default_x.copy()
    lc = _lcm.LCM(args.url)
    fd = lc.fileno()
    lat, pending = [], {}
    got = {"n": 0, "last": None}

    def on_command(channel, data):
        now = time.monotonic_ns() // 1000
        su = COMMAND.header(data)[2]
        got["n"] += 1
        if su in pending:
            lat.append((now - pending.pop(su)) * 1e-6)
            got["last"] = su

    lc.subscribe(f"ROBOT_COMMAND_{tag}", on_command)

    def handle_until(deadline):
        while True:
            rest = deadline - time.monotonic()
            if rest <= 0:
                return
            if select.select((fd,), (), (), rest)[0]:
                lc.handle_timeout(0)

    seq = 0
    c0, w0 = time.process_time(), time.monotonic()
    end = w0 + args.duration
    lost = 0
    if args.mode == "ping":
        while time.monotonic() < end:
            seq += 1
            u = time.monotonic_ns() // 1000
            pending[u] = u
            lc.publish(f"ROBOT_STATE_{tag}", state_bytes(jm, x, u, seq))
            deadline = time.monotonic() + 0.2
            while got["last"] != u and time.monotonic() < deadline:
                rest = deadline - time.monotonic()
                if rest > 0 and select.select((fd,), (), (), rest)[0]:
                    lc.handle_timeout(0)
            if got["last"] != u:
                lost += 1
                pending.pop(u, None)
    else:
        period = 1.0 / args.rate
        nxt = w0
        while nxt < end:
            handle_until(nxt)
            seq += 1
            u = time.monotonic_ns() // 1000
            pending[u] = u
            if len(pending) > 5000:
                pending.pop(next(iter(pending)))
            lc.publish(f"ROBOT_STATE_{tag}", state_bytes(jm, x, u, seq))
            nxt += period
        handle_until(time.monotonic() + 0.05)
    wall = time.monotonic() - w0
    cpu = time.process_time() - c0
    for _ in range(3):
        lc.publish(f"DONE_{tag}", b"")
        time.sleep(0.01)
    return dict(states=seq, commands_received=got["n"], answered=len(lat), lost=lost,
                wall_s=wall, cpu_s=cpu, latency=lat)


def run_stack(stack, mode, url, duration, rate):
    """One stack, one test: (controller figures, robot figures)."""
    tag = f"{os.getpid()}_{stack}_{mode}"
    cmd = [sys.executable, "-m", "drake_dcm.apps.bench_lcm", "--controller-process",
           "--stack", stack, "--mode", mode, "--url", url, "--tag", tag]
    ctl = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = ctl.stdout.readline()
        if line.strip() != "ready":
            raise RuntimeError(f"controller process: {line}{ctl.stderr.read()[-2000:]}")
        args = argparse.Namespace(url=url, mode=mode, duration=duration, rate=rate)
        robot = _robot(args, tag)
        out, err = ctl.communicate(timeout=60)
    finally:
        if ctl.poll() is None:
            ctl.kill()
    if ctl.returncode:
        raise RuntimeError(f"controller process failed: {err[-2000:]}")
    return json.loads(out.strip().splitlines()[-1]), robot


def summarise(stack, mode, c, r):
    lat = summary_stats(r["latency"], "us")
    n = max(r["answered"], 1)
    row = dict(stack=stack, mode=mode, states=r["states"], answered=r["answered"],
               lost=r["lost"] if mode == "ping" else
               max(0, int(round(c["sim_s"] / PERIOD)) - r["commands_received"]),
               latency_us=lat, robot_cpu_us_per_state=r["cpu_s"] / max(r["states"], 1) * 1e6,
               controller_cpu_s=c["cpu_s"], controller_wall_s=c["wall_s"],
               fragments=c["fragments"])
    if mode == "ping":
        row["round_trips_per_s"] = r["answered"] / r["wall_s"]
        row["controller_cpu_us_per_round_trip"] = c["cpu_s"] / n * 1e6
    else:
        row["controller_cpu_s_per_s"] = c["cpu_s"] / max(c["sim_s"], 1e-9)
        row["controller_cpu_us_per_state"] = c["cpu_s"] / max(r["states"], 1) * 1e6
        row["realtime_factor"] = c["sim_s"] / max(c["wall_s"], 1e-9)
    return row


def codec_table(repeats: int = 20000) -> list[dict]:
    """Microseconds per message of the generated lcm-gen Python and of wire.py."""
    import timeit
    from drake_dcm.lcm_io.joint_map import JointMap, state_bytes
    from drake_dcm.lcm_io.wire import COMMAND, STATE
    from drake_dcm.lcmtypes import robot_command_t, robot_state_t
    from drake_dcm.stations.hardware_station import controller_plant
    from drake_dcm.config.load import load_scenario
    from drake_dcm.systems.lcm.robot_command_encoder import RobotCommandEncoder
    plant = controller_plant(load_scenario("paper_fig2"))
    jm = JointMap(plant)
    data = state_bytes(jm, jm.default_x, 1, 1)
    msg = robot_state_t.decode(data)
    enc = RobotCommandEncoder(plant)
    z = np.zeros(plant.num_actuators())
    cmd = enc.build_bytes(z, z, z, z, z, 0, 1, 1, 1)
    cmsg = robot_command_t.decode(cmd)

    def us(f):
        return min(timeit.repeat(f, number=repeats // 5, repeat=5)) / (repeats // 5) * 1e6

    def lcmgen_state_arrays():
        m = robot_state_t.decode(data)
        return np.asarray(m.joint_position), np.asarray(m.joint_velocity), \
            np.asarray(m.joint_torque)
    return [
        dict(what="robot_state_t decode", lcmgen_us=us(lambda: robot_state_t.decode(data)),
             lcmgen_to_arrays_us=us(lcmgen_state_arrays), wire_us=us(lambda: STATE.parse(data))),
        dict(what="robot_state_t encode", lcmgen_us=us(msg.encode),
             wire_us=us(lambda: state_bytes(jm, jm.default_x, 1, 1))),
        dict(what="robot_command_t decode", lcmgen_us=us(lambda: robot_command_t.decode(cmd)),
             wire_us=us(lambda: COMMAND.parse(cmd))),
        dict(what="robot_command_t encode", lcmgen_us=us(cmsg.encode),
             wire_us=us(lambda: enc.build_bytes(z, z, z, z, z, 0, 1, 1, 1))),
    ]


def run(url, stacks=STACKS, modes=("ping", "stream"), duration=5.0, rate=1000.0,
        out=sys.stdout):
    rows = []
    print(f"LCM stacks on {url}: controller side as `drake-dcm controller` builds it "
          f"(commands every {PERIOD * 1e3:g} ms), robot side python lcm", file=out)
    for mode in modes:
        for stack in stacks:
            c, r = run_stack(stack, mode, url, duration, rate)
            row = summarise(stack, mode, c, r)
            rows.append(row)
            lat = row["latency_us"]
            if mode == "ping":
                print(f"  ping   {stack:>5}: {row['round_trips_per_s']:7.0f} round trips/s, "
                      f"controller CPU {row['controller_cpu_us_per_round_trip']:6.1f} us per "
                      f"round trip, robot {row['robot_cpu_us_per_state']:5.1f} us; latency "
                      f"median {lat['median']:6.0f} us, p99 {lat['p99']:6.0f}, max "
                      f"{lat['max']:6.0f}; lost {row['lost']}", file=out, flush=True)
            else:
                print(f"  stream {stack:>5}: {rate:g} Hz for {duration:g} s, controller "
                      f"{row['controller_cpu_s_per_s']:.3f} CPU-s per s "
                      f"({row['controller_cpu_us_per_state']:5.1f} us per state), real-time "
                      f"factor {row['realtime_factor']:.2f}; robot "
                      f"{row['robot_cpu_us_per_state']:5.1f} us per state; latency median "
                      f"{lat['median']:6.0f} us, p99 {lat['p99']:6.0f}, max {lat['max']:6.0f}; "
                      f"commands lost {row['lost']}", file=out, flush=True)
    codec = codec_table()
    print("codecs, us per message (in process):", file=out)
    for c in codec:
        extra = f" (+ arrays {c['lcmgen_to_arrays_us']:.1f})" if "lcmgen_to_arrays_us" in c else ""
        print(f"  {c['what']:<24} lcm-gen {c['lcmgen_us']:5.1f}{extra}   wire.py "
              f"{c['wire_us']:5.1f}", file=out, flush=True)
    return dict(url=url, stacks=rows, codecs=codec)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--controller-process", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--stack", choices=STACKS)
    p.add_argument("--mode", choices=("ping", "stream"))
    p.add_argument("--tag")
    p.add_argument("--url", default="udpm://239.255.76.67:7667?ttl=0")
    args = p.parse_args(argv)
    if args.controller_process:
        _controller_main(args)
        return 0
    run(args.url)
    return 0


if __name__ == "__main__":
    sys.exit(main())
