"""`drake-dcm sweep`: the largest push each controller mode recovers, against physics.

For every mode x direction (x push start) the largest recovered force is found
by bisection on a grid of ``--tol`` newtons; every grid force below it is then
simulated too, because recovery need not be monotone: failures below the found
force are reported as gaps. The analytic capturability limit for the same
parameters (:mod:`drake_dcm.model.capturability`) is the yardstick: ratio = found/limit.

Simulations run in worker processes (all local cores by default) or on a Dask
cluster (``--dask ADDRESS``), in jobs of a few cases of one mode and push start.
Each worker (thread) simulates the part before the push once and continues each case
from a copy of its state (:class:`drake_dcm.simulation.lipm.SharedPrefix`, same
verdicts as full runs). The finished cases are written to ``--out`` as they come
(atomically, at most once a second, and whenever a round ends or the sweep stops),
and ``--resume FILE`` skips the cases a file already holds.
"""
from __future__ import annotations

from drake_dcm.errors import UserError

import concurrent.futures as cf
import dataclasses as dc
import json
import math
import multiprocessing as mp
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np

from drake_dcm.model import capturability as cap
from drake_dcm.config.scenario import MODES
from drake_dcm.config.load import validate

DIRECTIONS = {"fwd": (1.0, 0.0), "back": (-1.0, 0.0), "left": (0.0, 1.0), "right": (0.0, -1.0)}


# Cases per job, at most: small, so that the workers end within a few seconds of each
# other and results are written often. A worker simulates each (mode, push start)'s
# pre-push part (~0.3 s of one core) once and keeps it for its later jobs (SharedPrefix).
JOB_CASES = 8


@dc.dataclass(frozen=True)
class Case:
    mode: str
    direction: str
    start: float
    force: float

    @property
    def key(self) -> str:
        return f"{self.mode}|{self.direction}|{self.start:.4f}|{self.force:.4f}"


def case_scenario(s, case: Case):
    d = np.array(DIRECTIONS[case.direction])
    return validate(dc.replace(
        s, mpc=dc.replace(s.mpc, mode=case.mode),
        push=dc.replace(s.push, force=[float(v) for v in case.force * d], start=case.start)))


def run_case(s, model: str, case: Case, early_stop: bool = True) -> dict:
    """One closed-loop simulation -> its verdict (runs in a worker)."""
    sc = case_scenario(s, case)
    t0 = time.perf_counter()
    if model == "humanoid":
        from drake_dcm.simulation.humanoid import run_humanoid_verdict
        recovered, fell_at = run_humanoid_verdict(sc, early_stop=early_stop)
    else:
        v = _lipm_verdict(sc, early_stop)
        recovered, fell_at = v["recovered"], v["fell_at"]
    return dict(mode=case.mode, direction=case.direction, start=case.start, force=case.force,
                recovered=bool(recovered), fell_at=fell_at, wall_s=time.perf_counter() - t0)


_PREFIX = threading.local()     # each thread's SharedPrefix (Dask workers run jobs in threads)


def _lipm_verdict(sc, early_stop: bool) -> dict:
    """The LIPM verdict; the cases of one mode and push start share their simulation up
    to the push."""
    from drake_dcm.simulation.lipm import SharedPrefix
    if not hasattr(_PREFIX, "shared"):
        _PREFIX.shared = SharedPrefix()
    return _PREFIX.shared.verdict(sc, early_stop)


def run_job(s, model: str, cases: list[Case], early_stop: bool = True) -> list[dict]:
    """The cases of one job, all of one (mode, push start), in order (runs in a worker)."""
    extra = () if early_stop else (False,)
    return [run_case(s, model, c, *extra) for c in cases]


def make_jobs(cases: list[Case], chunk: int) -> list[list[Case]]:
    """Jobs of at most ``chunk`` cases of one (mode, push start) each: the runs that share
    their pre-push part. A group's cases are dealt round-robin, so that the costly ones
    (near a threshold, where OSQP hits its iteration cap) spread over its jobs."""
    groups: dict[tuple, list[Case]] = {}
    for c in cases:
        groups.setdefault((c.mode, c.start), []).append(c)
    jobs = []
    for g in groups.values():
        n = -(-len(g) // chunk)
        jobs += [g[i::n] for i in range(n)]
    return jobs


# ------------------------------------------------------------------ runners
class LocalRunner:
    def __init__(self, workers: int):
        # One BLAS / OpenMP thread per worker: the workers fill the cores already.
        # Spawned workers inherit it.
        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ[var] = "1"
        self.pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))

    def submit(self, fn, *args):
        return self.pool.submit(fn, *args)

    def wait_any(self, futures):
        return cf.wait(futures, return_when=cf.FIRST_COMPLETED)[0]

    def close(self):
        self.pool.shutdown(cancel_futures=True)


class SerialRunner:
    """Runs each case in this process (tests, debugging)."""

    def submit(self, fn, *args):
        f = cf.Future()
        f.set_result(fn(*args))
        return f

    def wait_any(self, futures):
        return set(futures)

    def close(self):
        pass


class DaskRunner:
    def __init__(self, address: str, timeout: float = 8.0):
        from distributed import Client
        try:
            self.client = Client(address, timeout=timeout)
        except Exception as e:  # unreachable or not a scheduler
            raise UserError(f"--dask: cannot connect to {address} within {timeout:.0f} s "
                             f"({type(e).__name__})")

    def submit(self, fn, *args):
        return self.client.submit(fn, *args, pure=False)

    def wait_any(self, futures):
        from distributed import wait
        return wait(list(futures), return_when="FIRST_COMPLETED").done

    def close(self):
        self.client.close()


# ------------------------------------------------------------------ yardstick
def nominal_dcm(plan, height, t: float, dt: float = 1e-3) -> np.ndarray:
    """The plan's DCM reference xi(t) = int_t^inf omega e^{-omega (s - t)} cop_ref(s) ds."""
    w = float(height.omega(t))
    s = np.arange(t, t + 12.0 / w, dt)
    refs = np.array([plan.cop_reference(si) for si in s])
    kern = w * np.exp(-w * (s - t)) * dt
    return (kern[:, None] * refs).sum(axis=0) / kern.sum()


def capturability_limit(s, case: Case) -> float | None:
    """The analytic max push for the case's parameters, or None outside single support.
    Modes with ``timing`` choose the step timing (:func:`capturability_timed`), the others
    keep the plan's."""
    if "timing" in case.mode:
        timed = capturability_timed(s, case)
        return None if timed is None else timed.f_max
    problem = _yardstick_problem(s, case)
    if problem is None:
        return None
    p, n_steps, args, _ = problem
    return cap.max_push(p, case.direction, n_steps, "cmp" in case.mode, **args)


def capturability_timed(s, case: Case):
    """:func:`~drake_dcm.model.capturability.max_push_timed` for the case, the timing
    within ``s.mpc.timing``'s bounds and the reach following it (:func:`swing_reach_rule`):
    a TimedPush (F_max and its timeline), or None outside single support."""
    problem = _yardstick_problem(s, case)
    if problem is None:
        return None
    p, n_steps, args, rule = problem
    first, later = rule or (None, None)
    bounds = cap.TimingBounds.from_scenario(s)
    return cap.max_push_timed(p, case.direction, n_steps, "cmp" in case.mode, bounds,
                              first_reach_of_t1=first, swing_reach_of_ssp=later, **args)


def _yardstick_problem(s, case: Case):
    """(params on the plan's timing, step count, the other max_push arguments, the
    swing-reach rule) of the case, or None outside single support."""
    from drake_dcm.model.gait import FootstepPlan
    from drake_dcm.model.height import HeightPlan
    plan = FootstepPlan.from_scenario(s)
    height = HeightPlan.from_scenario(s, plan)
    phase = plan.phase(case.start)
    if len(phase.support) != 1 or phase.step < 0:
        return None
    j = phase.step
    stance = plan.nominal[phase.support[0]]
    d = np.array(DIRECTIONS[case.direction])
    rule = swing_reach_rule(s, plan, j, case.start, stance, d)
    sl = s.mpc.step_limits
    p = cap.CapturabilityParams(
        mass=s.robot.mass, dz=float(height.z(case.start) - height.ground_at(case.start)),
        foot_half_x=plan.foot_half[0], foot_half_y=plan.foot_half[1],
        max_step_forward=sl.max_forward, max_step_backward=sl.max_backward,
        min_width=sl.min_width, max_width=sl.max_width, ssp=plan.ssp, dsp=plan.middle_dsp,
        t_into_ssp=case.start - plan.liftoff[j], push_duration=s.push.duration,
        hdot_max=s.robot.hdot_max, h_max=s.robot.h_max,
        **_on_plan_timing(rule, plan, j, case.start))
    planned = None
    if "steps" not in case.mode:
        planned = [float((plan.nominal[2 + k] - stance) @ d) for k in range(j, plan.n_steps)]
    regions, edges = terrain_bounds(plan, phase.support[0], j, d)
    xi0 = float((nominal_dcm(plan, height, case.start) - stance) @ d)
    # The controller's plan fixes the step count: every remaining step is taken.
    args = dict(xi0=xi0, swing_side=plan.sides[2 + j], planned=planned, exact=True,
                regions=regions, edges=edges)
    return p, plan.n_steps - j, args, rule


def swing_reach_rule(s, plan, j: int, t: float, stance, d):
    """The swing-reach rule along the push direction ``d`` as functions of the timing:
    (first, later), ``first(T)`` the interval (along s from the ``stance`` foot's centre)
    footstep j's swing foot, on its nominal path at t, can still land in with T left, and
    ``later(T)`` the reach of a whole swing of duration T from rest; None without swing
    limits."""
    from drake_dcm.model.swing_reach import (SwingLimits, evaluate, previous_same_side,
                                             reach_interval, rest_reach)
    limits = SwingLimits.from_scenario(s)
    if not limits.active:
        return None
    p0 = plan.nominal[previous_same_side(plan)[j]]
    x, v, a = evaluate(p0, np.zeros(2), np.zeros(2), plan.nominal[2 + j], plan.ssp,
                       t - plan.liftoff[j])

    def first(T: float) -> tuple[float, float]:
        return _along(*reach_interval(x, v, a, T, limits), stance, d)

    return first, lambda T: rest_reach(T, limits)


def _on_plan_timing(rule, plan, j: int, t: float) -> dict:
    """The :func:`swing_reach_rule` ``rule`` at the plan's touchdown of footstep j and its
    swing duration, as the capturability's ``first_step_reach`` and ``swing_reach``; {}
    without swing limits (rule None)."""
    if rule is None:
        return {}
    first, later = rule
    return dict(first_step_reach=first(plan.touchdown[j] - t), swing_reach=later(plan.ssp))


def _along(lo, hi, origin, d) -> tuple[float, float]:
    """The interval [lo, hi] (two corners) as seen along ``d`` from ``origin``."""
    a, b = (float((np.asarray(e) - origin) @ d) for e in (lo, hi))
    return min(a, b), max(a, b)


def terrain_bounds(plan, stance: int, j: int, d):
    """(regions, edges) of :func:`~drake_dcm.model.capturability.max_push` along the push
    direction ``d`` for the stance foothold ``stance`` and the footsteps from ``j`` on:
    each step's region along s, and each foot's surface's far edge along s (its
    support, ``plan.support_margin`` inside the edges); (None, None) on flat ground."""
    if not (plan.clipped or plan.has_regions):
        return None, None
    from drake_dcm.model.terrain import support_rectangle
    st = plan.nominal[stance]
    regions = []
    for k in range(j, plan.n_steps):
        lo, hi = plan.regions[2 + k]
        regions.append(_along(lo, hi, st, d) if np.all(np.isfinite([lo, hi])) else None)
    edges = []
    for f in [stance] + list(range(2 + j, 2 + plan.n_steps)):
        sf = plan.surfaces[f]
        edges.append(_along(*support_rectangle(sf, plan.support_margin), st, d)[1]
                     if sf is not None and sf.bounded else math.inf)
    return regions, edges


# ------------------------------------------------------------------ the sweep
class Sweep:
    def __init__(self, s, model, modes, directions, starts, tol, max_force, out, runner,
                 done=None, progress=True, early_stop=True):
        self.s, self.model, self.modes, self.directions = s, model, modes, directions
        self.starts, self.tol, self.max_force = starts, tol, max_force
        self.out, self.runner = out, runner
        self.done: dict[str, dict] = dict(done or {})
        self.progress = progress
        self.early_stop = early_stop
        self._jobs: dict = {}            # submitted future -> its cases
        self._running: set[str] = set()  # keys of the cases submitted, not yet done
        self._fillers: set = set()       # the filler futures not yet done
        self._unwritten = False          # cases done since the last write
        self._written_at = -math.inf     # time.monotonic() of the last write
        self.limits = {}
        for m in modes:
            for dname in directions:
                for st in starts:
                    self.limits[(m, dname, st)] = capturability_limit(
                        self.s, Case(m, dname, st, 0.0))

    # Cases of later rounds kept queued while a round runs, at most (a few: a queued
    # case delays the next round by its run).
    FILLER = 2
    # Seconds between writes of --out while cases finish (each write is the whole
    # file: ~10 ms at 1500 cases, which after every job cost the workers' cores ~3 s
    # over a sweep); the cases done are always written when a round ends or stops.
    WRITE_INTERVAL = 1.0

    def run_all(self, cases: list[Case], desc: str, filler=()) -> None:
        """Simulate the ``cases`` not done yet; return when they are done. While the last
        of them run, idle workers take single cases from ``filler`` (cases a later round
        needs anyway), at most FILLER queued at a time."""
        todo = [c for c in dict.fromkeys(cases) if c.key not in self.done and c.key not in self._running]
        wanted = {c.key for c in cases if c.key not in self.done}
        from tqdm import tqdm
        # At least 16 jobs where there are that many cases: a bisection round's cases each
        # go alone, so that the workers finish the round together.
        chunk = max(1, min(JOB_CASES, len(todo) // 16))
        for job in make_jobs(todo, chunk):
            self._submit(job, filler=False)
        spare = (c for c in filler if c.key not in self.done and c.key not in self._running)
        bar = tqdm(total=len(wanted), desc=desc, disable=not self.progress or not wanted, leave=False)
        try:
            while wanted & self._running:
                while len(self._fillers) < self.FILLER:
                    c = next(spare, None)
                    if c is None:
                        break
                    self._submit([c], filler=True)
                for fut in self.runner.wait_any(list(self._jobs)):
                    self._fillers.discard(fut)
                    for c, r in zip(self._jobs.pop(fut), fut.result()):
                        self.done[c.key] = r
                        self._running.discard(c.key)
                        self._unwritten = True
                        bar.update(c.key in wanted)
                if time.monotonic() - self._written_at >= self.WRITE_INTERVAL:
                    self.write()
        finally:
            bar.close()
            if self._unwritten:      # (also when interrupted: what is done is kept)
                self.write()

    def _submit(self, job: list[Case], filler: bool) -> None:
        fut = self.runner.submit(run_job, self.s, self.model, job, self.early_stop)
        self._jobs[fut] = job
        self._running.update(c.key for c in job)
        if filler:
            self._fillers.add(fut)

    def recovered(self, c: Case) -> bool:
        return self.done[c.key]["recovered"]

    def search(self) -> dict:
        grid = int(round(self.max_force / self.tol))
        pairs = [(m, d, st) for m in self.modes for d in self.directions for st in self.starts]
        lo = {p: 0 for p in pairs}
        hi = {p: grid for p in pairs}
        self.run_all([Case(*p, 0.0) for p in pairs] + [Case(*p, grid * self.tol) for p in pairs],
                     "brackets")
        active = []
        for p in pairs:
            if not self.recovered(Case(*p, 0.0)):
                hi[p] = 0            # the unpushed walk already fails
            elif self.recovered(Case(*p, grid * self.tol)):
                lo[p] = grid         # recovers everything tried
            else:
                active.append(p)
        while active:
            # the grid below each cell's recovered force is needed in any case (lo only
            # grows): it fills the workers while a round's slowest cases run
            below = [Case(*p, k * self.tol) for k in range(1, max(lo.values()) + 1)
                     for p in pairs if k < lo[p]]
            self.run_all([Case(*p, ((lo[p] + hi[p]) // 2) * self.tol) for p in active], "bisection",
                         filler=below)
            for p in active:
                mid = (lo[p] + hi[p]) // 2
                if self.recovered(Case(*p, mid * self.tol)):
                    lo[p] = mid
                else:
                    hi[p] = mid
            active = [p for p in active if hi[p] - lo[p] > 1]
        self.run_all([Case(*p, k * self.tol) for p in pairs for k in range(1, lo[p])], "below")
        return self.table(lo, grid)

    def table(self, lo, grid) -> dict:
        rows = {}
        for (m, d, st), k in lo.items():
            found = k * self.tol
            gaps = [i * self.tol for i in range(1, k)
                    if not self.recovered(Case(m, d, st, i * self.tol))]
            limit = self.limits[(m, d, st)]
            rows.setdefault(m, {}).setdefault(d, {})[f"{st:.3f}"] = dict(
                max_force_N=found, at_search_limit=k == grid, gaps_N=gaps,
                capturability_limit_N=limit,
                ratio=(found / limit) if limit else None)
        return rows

    def write(self, table=None, elapsed=None) -> None:
        if not self.out:
            return
        doc = dict(scenario=self.s.name, model=self.model, tol_N=self.tol, max_force_N=self.max_force,
                   modes=self.modes, directions=self.directions, starts=self.starts,
                   cases=sorted(self.done.values(), key=lambda c: (c["mode"], c["direction"],
                                                                   c["start"], c["force"])))
        if self.model == "humanoid":
            doc["robot"] = self.s.humanoid.robot
        if table is not None:
            doc["table"] = table
            doc["elapsed_s"] = elapsed
        tmp = Path(str(self.out) + ".tmp")
        tmp.write_text(json.dumps(doc, indent=1))
        os.replace(tmp, self.out)
        self._unwritten, self._written_at = False, time.monotonic()


def load_resume(path: str, s, model) -> dict:
    try:
        doc = json.loads(Path(path).read_text())
        cases = doc["cases"]
        if doc.get("scenario") != s.name or doc.get("model") != model:
            raise UserError(f"--resume: {path} is a sweep of {doc.get('scenario')!r} "
                             f"({doc.get('model')}), not {s.name!r} ({model})")
        if model == "humanoid" and doc.get("robot", "humanoid") != s.humanoid.robot:
            raise UserError(f"--resume: {path} is a sweep on the robot "
                            f"{doc.get('robot', 'humanoid')!r}, not {s.humanoid.robot!r}")
        done = {}
        for c in cases:
            case = Case(str(c["mode"]), str(c["direction"]), float(c["start"]), float(c["force"]))
            done[case.key] = dict(mode=case.mode, direction=case.direction, start=case.start,
                                  force=case.force, recovered=bool(c["recovered"]),
                                  fell_at=c.get("fell_at"), wall_s=float(c.get("wall_s", 0.0)))
        return done
    except UserError:
        raise
    except FileNotFoundError:
        raise UserError(f"--resume: no such file {path}")
    except (ValueError, KeyError, TypeError) as e:
        raise UserError(f"--resume: {path} is not a sweep results file ({type(e).__name__}: "
                         f"{str(e).splitlines()[0] if str(e) else 'bad content'})")


def format_table(table: dict, directions, starts) -> str:
    lines = []
    for st in starts:
        key = f"{st:.3f}"
        head = f"push start {st:.3f} s   " + "  ".join(f"{d:>22s}" for d in directions)
        lines += [head, "-" * len(head)]
        for mode, row in table.items():
            cells = []
            for d in directions:
                r = row[d][key]
                lim = r["capturability_limit_N"]
                txt = f"{r['max_force_N']:.0f}{'+' if r['at_search_limit'] else ''}"
                txt += f" / {lim:.0f} ({100 * r['ratio']:.0f}%)" if lim else " / -"
                if r["gaps_N"]:
                    txt += "*"
                cells.append(f"{txt:>22s}")
            lines.append(f"{mode:22s}" + "  ".join(cells))
        lines.append("cells: max recovered force / capturability limit (ratio) in N; "
                     "+ = recovered at the search limit; * = gaps below (see results)")
    return "\n".join(lines)


def _list(text, allowed, name):
    items = [t.strip() for t in text.split(",") if t.strip()]
    bad = [t for t in items if t not in allowed]
    if bad or not items:
        raise UserError(f"{name}: unknown value {(bad[0] if bad else text)!r} "
                         f"(one of {', '.join(allowed)})")
    return items


def cmd_sweep(args) -> int:
    from drake_dcm.apps.common import check_output_path, check_plot_path, scenario_with_overrides
    check_output_path(args.out or args.resume, "--out" if args.out else "--resume")
    check_plot_path(args.plot, "--plot")
    s = scenario_with_overrides(args)
    modes = _list(args.modes, MODES, "--modes")
    directions = _list(args.directions, tuple(DIRECTIONS), "--directions")
    if not args.tol > 0 or not math.isfinite(args.tol):
        raise UserError(f"--tol: must be > 0, got {args.tol}")
    if not args.max_force > args.tol or not math.isfinite(args.max_force):
        raise UserError(f"--max-force: must exceed --tol, got {args.max_force}")
    try:
        starts = ([float(v) for v in args.push_starts.split(",")] if args.push_starts
                  else [s.push.start])
    except ValueError:
        raise UserError(f"--push-starts: expected numbers, got {args.push_starts!r}")
    for st in starts:       # a push start the scenario refuses is refused before any run
        case_scenario(s, Case(modes[0], directions[0], st, 0.0))
    if args.model == "humanoid":
        from drake_dcm.apps.common import check_humanoid_height
        check_humanoid_height(s)
    if args.push_duration is not None:
        s.push.duration = args.push_duration
    done = load_resume(args.resume, s, args.model) if args.resume else {}
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers: must be >= 1, got {args.workers}")
    if args.dask:
        runner = DaskRunner(args.dask)
    else:
        runner = LocalRunner(args.workers or os.cpu_count() or 1)
    out = args.out or args.resume
    sweep = Sweep(s, args.model, modes, directions, starts, args.tol, args.max_force, out, runner,
                  done=done, progress=not args.json and sys.stderr.isatty(),
                  early_stop=not args.no_early_stop)
    t0 = time.perf_counter()
    try:
        table = sweep.search()
    finally:
        runner.close()
    elapsed = time.perf_counter() - t0
    sweep.write(table, elapsed)
    if args.plot:
        from drake_dcm.evaluation.plots import plot_sweep
        plot_sweep(table, directions, starts, args.plot, title=f"{s.name} [{args.model}]")
    if args.json:
        print(json.dumps(dict(table=table, elapsed_s=elapsed, cases=len(sweep.done))))
    else:
        print(format_table(table, directions, starts))
        print(f"{len(sweep.done)} cases, {elapsed:.1f} s wall")
    return 0


def add_parser(sub):
    p = sub.add_parser("sweep", help="largest recovered push per mode and direction")
    p.add_argument("scenario")
    from drake_dcm.apps.common import add_robot_argument
    add_robot_argument(p)
    p.add_argument("--model", choices=("lipm", "humanoid"), default="lipm")
    p.add_argument("--modes", default=",".join(MODES))
    p.add_argument("--directions", default="fwd,back,left,right")
    p.add_argument("--push-starts", help="comma-separated push start times (s)")
    p.add_argument("--push-duration", type=float)
    p.add_argument("--tol", type=float, default=5.0, help="force resolution (N)")
    p.add_argument("--max-force", type=float, default=1200.0, help="search upper bound (N)")
    p.add_argument("--out", help="results JSON, written as cases finish")
    p.add_argument("--resume", help="skip the cases this results file holds (and extend it)")
    p.add_argument("--plot", help="bar chart (.png)")
    p.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    p.add_argument("--dask", help="address of a Dask distributed scheduler")
    p.add_argument("--no-early-stop", action="store_true",
                   help="run every LIPM case to the end (default: stop once captured in the "
                        "final stance, same verdict)")
    p.add_argument("--json", action="store_true")
    from drake_dcm.apps.common import add_set_argument
    add_set_argument(p)
    p.set_defaults(func=cmd_sweep)
