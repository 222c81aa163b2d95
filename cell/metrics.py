"""Episode metrics: what was seen, attempted, grasped and sorted, and why attempts failed."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

FAILURE_REASONS = ("unreachable", "no_grasp", "missed", "slipped", "dropped", "collision", "wrong_bin", "timeout")


@dataclass
class EpisodeSummary:
    planner: str
    seed: int
    objects_seen: int = 0
    targets_seen: int = 0
    attempts: int = 0
    grasp_successes: int = 0
    grasp_success_rate: float = 0.0
    placed: int = 0
    sorted_correct: int = 0
    sort_accuracy: float = 0.0
    recovery: float = 0.0
    """Targets sorted into their correct bin / targets seen."""
    picks_per_minute: float = 0.0
    """Objects placed in a sorting bin per simulated minute."""
    sim_seconds: float = 0.0
    wall_seconds: float = 0.0
    real_time_factor: float = 0.0
    planner_ms_median: float = 0.0
    cycle_s_median: float = 0.0
    failures: dict[str, int] = field(default_factory=lambda: {r: 0 for r in FAILURE_REASONS})
    interventions: int = 0
    """Objects an operator had to take off the gripper between picks (hooked on a finger)."""
    conveyor_speed_mps: float = 0.0
    targets: list[str] = field(default_factory=list)
    objects_spawned: int = 0
    timing_ms_median: dict[str, float] = field(default_factory=dict)

    def finish(self, *, planner_ms: list[float], cycles_s: list[float]) -> "EpisodeSummary":
        def ratio(a, b):
            return float(a / b) if b else 0.0

        self.grasp_success_rate = ratio(self.grasp_successes, self.attempts)
        self.sort_accuracy = ratio(self.sorted_correct, self.placed)
        self.recovery = ratio(self.sorted_correct, self.targets_seen)
        self.picks_per_minute = ratio(self.placed * 60.0, self.sim_seconds)
        self.real_time_factor = ratio(self.sim_seconds, self.wall_seconds)
        self.planner_ms_median = float(np.median(planner_ms)) if planner_ms else 0.0
        self.cycle_s_median = float(np.median(cycles_s)) if cycles_s else 0.0
        return self

    def to_dict(self) -> dict:
        d = asdict(self)
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = round(v, 4)
        return d

    def table(self) -> str:
        """A readable summary for the terminal."""
        rows = [
            ("planner", self.planner), ("seed", self.seed), ("belt speed", f"{self.conveyor_speed_mps:.2f} m/s"),
            ("objects seen / targets seen", f"{self.objects_seen} / {self.targets_seen}"),
            ("attempts", self.attempts),
            ("grasp success", f"{self.grasp_successes}/{self.attempts} = {100 * self.grasp_success_rate:.1f} %"),
            ("placed / sorted correctly", f"{self.placed} / {self.sorted_correct}"),
            ("sort accuracy", f"{100 * self.sort_accuracy:.1f} %"),
            ("recovery", f"{100 * self.recovery:.1f} %"),
            ("picks per minute (sim)", f"{self.picks_per_minute:.1f}"),
            ("cycle time median", f"{self.cycle_s_median:.2f} s"),
            ("planner median", f"{self.planner_ms_median:.2f} ms" + (
                " (" + ", ".join(f"{k} {v:.1f}" for k, v in self.timing_ms_median.items()) + ")"
                if len(self.timing_ms_median) > 1 else "")),
            ("sim / wall time", f"{self.sim_seconds:.1f} s / {self.wall_seconds:.1f} s (x{self.real_time_factor:.1f})"),
        ]
        fails = ", ".join(f"{k} {v}" for k, v in self.failures.items() if v) or "none"
        rows.append(("failures", fails))
        rows.append(("interventions", f"{self.interventions} (objects taken off the gripper)"))
        w = max(len(k) for k, _ in rows)
        return "\n".join(f"  {k:<{w}}  {v}" for k, v in rows)
