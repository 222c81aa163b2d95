"""Speed and success benchmark of the control stack: ``python -m control.benchmark [--seed N] [--json PATH]``.

Measures
- top-down IK over random pick-zone grasps (world x in [-0.3, 0.3] m, y in [-0.2, 0.2] m, z in
  [0.76, 0.95] m, yaw in [-pi, pi)) with the cell's arm mount, alternating a cold start from
  ``HOME_Q_RAD`` and a warm start from the previous solution: success rate at 1 mm / 1 deg and ms per target;
- ruckig: microseconds per 6-DoF segment for the bare ``Ruckig.calculate`` and for :func:`plan_segment`
  (input checks, calculation, position-range check), over random moves that end at a belt-like velocity.

Targets: IK median <= 1 ms per target, ruckig median <= 20 us per segment. Timings are wall-clock on
this process's CPU; run on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import ruckig

import robots
from control.frames import mount_transform
from control.ik import TopDownIK
from control.trajectory import DEFAULT_JOINT_LIMITS, plan_segment

#: The cell's arm mount (base at world (0, -0.45, 0.75), base +x = world +y). Mirrors the cell's layout;
#: control may not import cell.
CELL_T_WORLD_BASE = mount_transform(position_m=[0.0, -0.45, 0.75], yaw_rad=np.pi / 2)


@dataclass(frozen=True)
class BenchmarkResult:
    """Figures of one benchmark run (times in ms for IK, us for ruckig)."""

    seed: int
    ik_targets: int
    ik_success_rate: float
    ik_median_ms: float
    ik_p99_ms: float
    ik_median_iterations: float
    ruckig_segments: int
    ruckig_calculate_median_us: float
    ruckig_calculate_p99_us: float
    plan_segment_median_us: float
    plan_segment_p99_us: float


def benchmark_ik(*, seed: int, n_targets: int) -> tuple[float, np.ndarray, np.ndarray]:
    """(success rate, seconds per target, iterations per target) over random pick-zone grasps."""
    rng = np.random.default_rng(seed)
    ik = TopDownIK(arm="ur5e")
    xyz = np.column_stack([rng.uniform(-0.3, 0.3, n_targets), rng.uniform(-0.2, 0.2, n_targets),
                           rng.uniform(0.76, 0.95, n_targets)])
    yaws = rng.uniform(-np.pi, np.pi, n_targets)
    q_prev = robots.HOME_Q_RAD.copy()
    times, iterations, ok = np.empty(n_targets), np.empty(n_targets), 0
    for i in range(n_targets):
        q_start = robots.HOME_Q_RAD if i % 2 == 0 else q_prev
        t0 = time.perf_counter()
        result = ik.solve(position_m=xyz[i], yaw_rad=float(yaws[i]), q_start_rad=q_start,
                          T_world_base=CELL_T_WORLD_BASE)
        times[i] = time.perf_counter() - t0
        iterations[i] = result.iterations
        if result.converged:
            ok += 1
            q_prev = result.q_rad
    return ok / n_targets, times, iterations


def benchmark_ruckig(*, seed: int, n_segments: int) -> tuple[np.ndarray, np.ndarray]:
    """(seconds per bare ``calculate``, seconds per :func:`plan_segment`) over random 6-DoF moves."""
    rng = np.random.default_rng(seed)
    starts = robots.HOME_Q_RAD + rng.uniform(-1.5, 1.5, (n_segments, 6))
    targets = robots.HOME_Q_RAD + rng.uniform(-1.5, 1.5, (n_segments, 6))
    start_vel = rng.uniform(-1.0, 1.0, (n_segments, 6))
    target_vel = rng.uniform(-0.3, 0.3, (n_segments, 6))  # a belt-speed TCP needs a few tenths of rad/s

    otg, inp = ruckig.Ruckig(6), ruckig.InputParameter(6)
    inp.max_velocity = DEFAULT_JOINT_LIMITS.velocity_rad_s.tolist()
    inp.max_acceleration = DEFAULT_JOINT_LIMITS.acceleration_rad_s2.tolist()
    inp.max_jerk = DEFAULT_JOINT_LIMITS.jerk_rad_s3.tolist()
    bare, wrapped = np.empty(n_segments), np.empty(n_segments)
    for i in range(n_segments):
        inp.current_position, inp.current_velocity = starts[i].tolist(), start_vel[i].tolist()
        inp.target_position, inp.target_velocity = targets[i].tolist(), target_vel[i].tolist()
        trajectory = ruckig.Trajectory(6)
        t0 = time.perf_counter()
        otg.calculate(inp, trajectory)
        bare[i] = time.perf_counter() - t0
    for i in range(n_segments):
        t0 = time.perf_counter()
        plan_segment(q_start=starts[i], qd_start=start_vel[i], q_target=targets[i], qd_target=target_vel[i])
        wrapped[i] = time.perf_counter() - t0
    return bare, wrapped


def run_benchmark(*, seed: int = 0, n_targets: int = 1000, n_segments: int = 5000) -> BenchmarkResult:
    """Run both benchmarks and collect the figures."""
    success, ik_s, ik_iters = benchmark_ik(seed=seed, n_targets=n_targets)
    bare_s, wrapped_s = benchmark_ruckig(seed=seed, n_segments=n_segments)
    return BenchmarkResult(
        seed=seed,
        ik_targets=n_targets,
        ik_success_rate=success,
        ik_median_ms=1e3 * float(np.median(ik_s)),
        ik_p99_ms=1e3 * float(np.percentile(ik_s, 99)),
        ik_median_iterations=float(np.median(ik_iters)),
        ruckig_segments=n_segments,
        ruckig_calculate_median_us=1e6 * float(np.median(bare_s)),
        ruckig_calculate_p99_us=1e6 * float(np.percentile(bare_s, 99)),
        plan_segment_median_us=1e6 * float(np.median(wrapped_s)),
        plan_segment_p99_us=1e6 * float(np.percentile(wrapped_s, 99)),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m control.benchmark", description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0, help="seed of the random targets and moves (default 0)")
    parser.add_argument("--targets", type=int, default=1000, help="IK targets (default 1000)")
    parser.add_argument("--segments", type=int, default=5000, help="ruckig segments (default 5000)")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    args = parser.parse_args(argv)
    if args.targets < 1 or args.segments < 1:
        parser.error("--targets and --segments must be at least 1")
    if args.seed < 0:
        parser.error("--seed must be >= 0")

    r = run_benchmark(seed=args.seed, n_targets=args.targets, n_segments=args.segments)
    ik_ok = "ok" if r.ik_median_ms <= 1.0 else "ABOVE the 1 ms target"
    rk_ok = "ok" if r.plan_segment_median_us <= 20.0 else "ABOVE the 20 us target"
    print(f"IK      {r.ik_targets} pick-zone targets: success {100 * r.ik_success_rate:.1f} % (1 mm, 1 deg), "
          f"median {r.ik_median_ms:.3f} ms, p99 {r.ik_p99_ms:.3f} ms, median {r.ik_median_iterations:.1f} "
          f"iterations [{ik_ok}]")
    print(f"ruckig  {r.ruckig_segments} segments: calculate median {r.ruckig_calculate_median_us:.1f} us, "
          f"p99 {r.ruckig_calculate_p99_us:.1f} us; plan_segment median {r.plan_segment_median_us:.1f} us, "
          f"p99 {r.plan_segment_p99_us:.1f} us [{rk_ok}]")
    payload = json.dumps(asdict(r), indent=2)
    print(payload)
    if args.json is not None:
        try:
            args.json.write_text(payload + "\n")
        except OSError as exc:
            print(f"error: cannot write {args.json} ({exc.strerror})", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
