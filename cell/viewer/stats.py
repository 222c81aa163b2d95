"""The stats panel's numbers: a snapshot of an episode's counts, and the success-over-time series."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


@dataclass
class RunStats:
    """Counts of an episode at simulated time `time_s` (see `cell.metrics.EpisodeSummary`)."""

    time_s: float
    planner: str
    seed: int
    status: str
    """"running", "paused" or "finished"."""
    attempts: int = 0
    grasps_decided: int = 0
    """Attempts whose hold check is done (all but the one under way, until its lift is checked)."""
    grasp_successes: int = 0
    placed: int = 0
    sorted_correct: int = 0
    objects_spawned: int = 0
    objects_on_belt: int = 0
    belt_speed_mps: float = 0.0
    failures: dict[str, int] = field(default_factory=dict)
    last_failure: str | None = None
    """"<category> at <t> s: <reason>" of the latest failed attempt."""
    real_time_factor: float | None = None

    @property
    def grasp_success_rate(self) -> float:
        """Successful grasps / decided grasps."""
        return self.grasp_successes / self.grasps_decided if self.grasps_decided else 0.0

    @property
    def sort_accuracy(self) -> float:
        return self.sorted_correct / self.placed if self.placed else 0.0

    @property
    def picks_per_minute(self) -> float:
        return 60.0 * self.placed / self.time_s if self.time_s > 0 else 0.0

    def counts(self) -> tuple:
        """What changes when an attempt or a failure is decided (not the clock)."""
        return (self.attempts, self.grasps_decided, self.grasp_successes, self.placed, self.sorted_correct,
                tuple(self.failures.items()))

    @classmethod
    def from_episode(cls, episode, *, status: str, real_time_factor: float | None = None) -> "RunStats":
        s = episode.summary
        fail = next((e for e in reversed(episode.events) if e["outcome"] == "failure"), None)
        last = None if fail is None else f"{fail['category']} at {fail['time_s']:.1f} s: {fail['reason']}"
        undecided = int(episode.attempt is not None and episode.attempt.held is None)
        return cls(float(episode.cell.time_s), episode.planner.name, int(episode.cell.config.seed), status,
                   s.attempts, s.attempts - undecided, s.grasp_successes, s.placed, s.sorted_correct, episode.objects_spawned,
                   len(episode.cell.pool.active_slots()), float(episode.cell.belt_speed_mps),
                   {k: v for k, v in s.failures.items() if v}, last, real_time_factor)

    def to_markdown(self) -> str:
        fails = ", ".join(f"{k} {v}" for k, v in self.failures.items()) or "none"
        speed = "" if self.real_time_factor is None else f" (x{self.real_time_factor:.1f} real time)"
        rows = [
            f"**{self.status}** · planner `{self.planner}` · seed {self.seed}",
            f"sim time: {self.time_s:.1f} s{speed}",
            f"attempts: {self.attempts}" + (" (one under way)" if self.attempts > self.grasps_decided else ""),
            f"grasp success: {self.grasp_successes}/{self.grasps_decided} = {100 * self.grasp_success_rate:.0f} %",
            f"sort accuracy: {self.sorted_correct}/{self.placed} = {100 * self.sort_accuracy:.0f} %",
            f"picks per minute: {self.picks_per_minute:.1f}",
            f"objects: {self.objects_on_belt} on the belt, {self.objects_spawned} spawned · belt {self.belt_speed_mps:.2f} m/s",
            f"failures: {fails}",
            f"last failure: {self.last_failure or 'none'}",
        ]
        return "  \n".join(rows)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["time_s"] = round(d["time_s"], 4)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "RunStats":
        return cls(**d)


def success_series(history: list[RunStats]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time s, grasp success %, sort accuracy %) at each snapshot of `history`; a rate is NaN (a gap in the
    plot) until its first grasp is decided or its first object placed."""
    t = np.array([s.time_s for s in history], float)
    grasp = np.array([100.0 * s.grasp_success_rate if s.grasps_decided else np.nan for s in history])
    sort = np.array([100.0 * s.sort_accuracy if s.placed else np.nan for s in history])
    return t, grasp, sort
