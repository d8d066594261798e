"""The benchmarks behind the choices: ``bench --controller``'s per-system timer charges each
system its own time only, the reduced-model and the controller-subdiagram replays run,
and ``bench --lcm``'s two-process round trip and its hand-written candidate transport
(which counts fragmented messages it cannot read)."""
import os
import time

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_dcm.apps import bench_controller as bc
from drake_dcm.apps import bench_lcm
from drake_dcm.config.load import load_scenario
from drake_dcm.errors import UserError
from drake_dcm.lcm_io.bus import open_lcm

URL = "udpm://239.255.76.67:7684?ttl=0"


def _spin(seconds):
    t0 = time.thread_time()
    while time.thread_time() - t0 < seconds:
        pass


class _Source(LeafSystem):
    def __init__(self):
        super().__init__()
        self.DeclareVectorOutputPort("y", 1, self._calc)

    def _calc(self, context, out):
        _spin(0.002)
        out.SetFromVector([1.0])


class _Sink(LeafSystem):
    def __init__(self):
        super().__init__()
        self._u = self.DeclareVectorInputPort("u", 1)
        self.DeclareDiscreteState(1)
        self.DeclarePeriodicDiscreteUpdateEvent(0.1, 0.0, self._update)

    def _update(self, context, state):
        _spin(0.001)
        state.get_mutable_vector(0).SetFromVector(self._u.Eval(context))


def test_system_timer_charges_a_system_its_own_time_only():
    timer = bc.SystemTimer(per_call=[(__name__, "_update")])
    b = DiagramBuilder()
    with timer.instrument():
        src, sink = b.AddSystem(_Source()), b.AddSystem(_Sink())
    b.Connect(src.get_output_port(), sink.get_input_port())
    sim = Simulator(b.Build())
    sim.Initialize()
    timer.reset()
    sim.AdvanceTo(0.45)                 # updates at 0, 0.1, .., 0.4
    own = timer.total[__name__]         # both systems live in this module
    inclusive = timer.samples[(__name__, "_update")]
    n = len(inclusive)
    assert n == 5 and timer.calls[__name__] == 2 * n   # each update evaluates the source
    assert n * 0.003 <= own < n * 0.003 + 0.01          # nothing counted twice
    assert all(0.003 <= d < 0.006 for d in inclusive)


def test_reduced_model_replay_reports_the_tick():
    s = load_scenario("paper_comparison")
    s.sim.settle_time = 0.0
    r = bc.lipm_controller(s)
    assert r["samples"]["mpc_tick_cpu"] >= 300
    assert r["systems_cpu_per_sim_s"]["dcm_mpc_controller"] > 0
    assert 0 < r["timings_ms"]["mpc_tick_cpu"]["median"] < 50
    assert r["cpu_per_sim_s"] >= r["systems_cpu_per_sim_s"]["dcm_mpc_controller"] * 0.9


def _standing(s):
    """(the humanoid-adjusted scenario, the robot's standing state [q, 0])."""
    from drake_dcm.config.humanoid import humanoid_scenario
    from drake_dcm.stations.hardware_station import controller_plant
    from drake_dcm.robots import load_robot
    s_run, _ = humanoid_scenario(s)
    plant = controller_plant(s_run)
    ctx = plant.CreateDefaultContext()
    load_robot(s_run.humanoid.robot).standing_posture(plant, ctx,
                                                       com_height=s_run.height.com_height)
    return s_run, np.concatenate([plant.GetPositions(ctx), np.zeros(plant.num_velocities())])


def test_controller_subdiagram_replay_over_a_standing_state():
    s = load_scenario("paper_fig2")
    s_run, x = _standing(s)
    times = np.arange(200) * s_run.humanoid.wbc_period
    r = bc.humanoid_controller(s, times, np.tile(x, (200, 1)), warmup=0.1)
    shares = r["systems_cpu_per_sim_s"]
    for name in ("whole_body_controller", "dcm_mpc_controller", "centroidal_estimator",
                 "swing_foot_trajectory", "dcm_tracking_law"):
        assert shares[name] > 0, shares
    assert r["samples"]["wbc_update_cpu"] == r["samples"]["wbc_solve_cpu"] >= 140
    assert r["samples"]["mpc_tick_cpu"] >= 28
    with pytest.raises(UserError, match="WBC period"):
        bc.humanoid_controller(s, times[::2], np.tile(x, (100, 1)))


def test_process_diagram_replay_sends_states_at_the_robots_rate():
    """The controller process's diagram is fed a state every ``lcm.state_period`` (1 ms),
    however far apart the recorded states are (one per WBC period, 8 ms), and stepped to
    the controller loop's stops: it handles as many messages as the process."""
    s = load_scenario("paper_fig2")
    s_run, x = _standing(s)
    times = np.arange(60) * s_run.humanoid.wbc_period
    r = bc.hardware_controller(s, times, np.tile(x, (60, 1)), warmup=0.1)
    assert r["states_per_sim_s"] == pytest.approx(1.0 / s_run.lcm.state_period, rel=0.02)
    assert r["systems_cpu_per_sim_s"]["robot_state_decoder"] > 0


def test_paced_process_replay_keeps_to_real_time():
    """``paced``: the replay sleeps until each stop's time, so it takes at least the
    simulated time in wall time (and its figures include what the sleeps cost)."""
    s = load_scenario("paper_fig2")
    s_run, x = _standing(s)
    times = np.arange(60) * s_run.humanoid.wbc_period
    r = bc.hardware_controller(s, times, np.tile(x, (60, 1)), warmup=0.1, paced=True)
    assert r["wall_s"] >= 0.98 * r["simulated_s"] > 0.3
    assert r["cpu_per_sim_s"] > 0 and r["samples"]["wbc_update_cpu"] > 0


@pytest.fixture(scope="module")
def route():
    try:
        open_lcm(URL)
    except UserError:
        pytest.skip("no multicast route on lo (ip route add 224.0.0.0/4 dev lo)")


def test_two_process_round_trip_on_the_drake_stack(route):
    c, r = bench_lcm.run_stack("drake", "ping", URL, 1.0, 1000.0)
    row = bench_lcm.summarise("drake", "ping", c, r)
    assert row["answered"] > 50 and row["lost"] == 0
    assert 0 < row["latency_us"]["median"] < 20000
    assert row["controller_cpu_us_per_round_trip"] > 0


def test_socket_candidate_counts_the_fragments_it_cannot_read(route):
    bus = bench_lcm.UdpmSocketBus(URL)
    channel = f"FRAG_{os.getpid()}"
    got = []
    bus.subscribe(channel, lambda ch, data: got.append(len(data)))
    bus.handle_timeout(0)
    sender = DrakeLcm(URL)
    sender.Publish(channel, b"x" * 100)             # one datagram
    sender.Publish(channel, b"y" * 150000)          # LC03 fragments
    t0 = time.monotonic()
    while (not got or bus.fragments < 3) and time.monotonic() - t0 < 2.0:
        bus.handle_timeout(10)
    assert got == [100] and bus.fragments >= 3


def test_bench_options_refuse_bad_input_before_any_work(tmp_path):
    from drake_dcm.apps.cli import main
    assert main(["bench", "--lcm", "--lcm-url", "udpm://10.0.0.1:7667"]) == 2
    assert main(["bench", "--lcm", "--duration", "0"]) == 2
    assert main(["bench", "--controller", "--states", str(tmp_path / "none.npz")]) == 2
    bad = tmp_path / "bad.npz"
    np.savez(bad, t=np.zeros(3))
    assert main(["bench", "--controller", "--states", str(bad)]) == 2


def test_timing_bench_replays_both_modes_over_the_same_ticks():
    from drake_dcm.apps import bench, bench_timing
    s = load_scenario("paper_comparison")
    s.push.force = [700.0, 0.0]            # a push the timing answers (it searches)
    rows = bench_timing.run(s, [40], 120, bench.configure)
    r = rows[0]
    assert r["N"] == 40 and r["ticks"] == 120
    assert 0 < r["searched_ticks"] < 120 and r["searched_us"]["median"] > 0
    assert r["fixed_us"]["median"] > 0 and r["timed_us"]["median"] > 0


def test_timing_bench_refuses_a_mode_without_steps(capsys):
    from drake_dcm.apps.cli import main
    assert main(["bench", "--timing", "--set", "mpc.mode=cop+cmp"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("drake-dcm: error: mpc.mode:")
