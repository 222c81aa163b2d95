"""The episode loop: objects stream in, the planner finds grasps, the arm picks and sorts, metrics.

Every physics step: the executor writes the arm's qpos and qvel from its trajectory and the finger
controls, MuJoCo steps the objects, the stream spawns, and objects that fell off the belt are removed.
A grasp has succeeded only if, 0.5 s after a 10 cm lift, the object touches both finger pads.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from cell.bins import RESIDUE_BIN
from cell.exceptions import ConfigError
from cell.grasp import WorldGrasp, gripper_opening_m
from cell.metrics import EpisodeSummary
from cell.planners import DEFAULT_PLANNER, Planner, PlanOutput
from cell.world import OBSERVE_Q_RAD, Cell
from cell.waste import CATEGORIES, OTHER_CATEGORY
from control import PickExecutor, PickPlanningError, PickRequest, TopDownIK, pad_contacts

HOLD_CHECK_AFTER_LIFT_S = 0.5
BIN_CHECK_AFTER_RELEASE_S = 0.6
PREGRASP_HEIGHT_M = 0.07
"""The descent starts at least this far above the grasp point..."""
PREGRASP_CLEARANCE_ABOVE_TOP_M = 0.04
"""...and with the pads (10 mm below the TCP) this far above the object's top, when the planner knows it,
so that the swing in never clips the object's rim."""
DEFAULT_PREGRASP_HEIGHT_M = 0.10
"""The descent length when the planner does not say where the object's top is."""


def pregrasp_height_m(grasp: WorldGrasp) -> float:
    """How far above the grasp point the descent starts: clear of the object's top."""
    top = grasp.info.get("top_z_m")
    if top is None:
        return DEFAULT_PREGRASP_HEIGHT_M
    return max(PREGRASP_HEIGHT_M, float(top) - float(grasp.position_m[2]) + PREGRASP_CLEARANCE_ABOVE_TOP_M + 0.01)


def pick_request(cell: Cell, grasp: WorldGrasp) -> tuple[PickRequest, str]:
    """The pick of `grasp` in `cell` (at the belt's current speed) and the name of the bin it goes to."""
    bin_name = cell.config.bins.bin_for_category(grasp.category)
    request = PickRequest(
        grasp_position_m=np.asarray(grasp.position_m, float), yaw_rad=grasp.yaw_rad,
        opening_m=gripper_opening_m(grasp.width_m), reference_time_s=grasp.time_s,
        belt_velocity_mps=np.array([cell.belt_speed_mps, 0.0, 0.0]), drop_position_m=cell.bins[bin_name].drop_point_m,
        pregrasp_height_m=pregrasp_height_m(grasp),
    )
    return request, bin_name


def check_bins_reachable(cell: Cell) -> None:
    """Raise ConfigError naming the first sorting bin whose drop point the arm cannot reach top-down."""
    ik = TopDownIK()
    for name, b in cell.bins.items():
        if name == RESIDUE_BIN:
            continue
        res = ik.solve(position_m=b.drop_point_m, yaw_rad=0.0, q_start_rad=OBSERVE_Q_RAD, T_world_base=cell.T_world_base)
        if not res.converged:
            x, y, _ = b.center_m
            raise ConfigError(f"bin {name!r} at ({x:.2f}, {y:.2f}) m is out of the arm's reach "
                              f"({res.reason}); move it closer to the arm base at (0.00, -0.45)")


@dataclass
class EpisodeConfig:
    planner: str = DEFAULT_PLANNER
    objects: int | None = 20
    """Stop after this many objects have entered and left the belt (None: run for `duration_s`)."""
    duration_s: float | None = None
    """Simulated seconds to run (None: until `objects` are done)."""
    targets: tuple[str, ...] | None = None
    """Categories to pick; None: every category that has a sorting bin."""
    max_sim_s: float = 1800.0


@dataclass
class Attempt:
    object_id: int
    category: str
    """The planner's class for the object (it chooses the bin)."""
    grasp: WorldGrasp
    plan: object
    bin_name: str
    t_start_s: float
    held: bool | None = None
    touched_at_close: bool = False
    collision: bool = False
    outcome: str | None = None
    reason: str | None = None
    t_end_s: float = 0.0
    landed_at: list | None = None
    body_id: int = -1
    true_category: str | None = None
    """The object's real category (None when the grasp was on no object): decides if the sort was correct."""


@dataclass
class EpisodeState:
    seen: set = field(default_factory=set)
    targets_seen: set = field(default_factory=set)
    last_skip: dict = field(default_factory=dict)  # object id -> reason it was skipped last
    done_ids: set = field(default_factory=set)  # attempted objects (one attempt per object)
    planner_ms: list = field(default_factory=list)
    cycles_s: list = field(default_factory=list)
    timing: dict = field(default_factory=dict)


class Episode:
    """One run of the cell with a planner. Use `run()`, or `step()` for a viewer loop."""

    def __init__(self, cell: Cell, planner: Planner, config: EpisodeConfig, *, events_path: Path | None = None):
        self.cell = cell
        self.planner = planner
        self.config = config
        bins = cell.config.bins
        if config.targets is None:
            self.targets = bins.target_categories
        else:
            self.targets = tuple(config.targets)
        unknown = [c for c in self.targets if c not in CATEGORIES and c != OTHER_CATEGORY]
        if unknown:
            raise ConfigError(f"unknown target categor{'ies' if len(unknown) > 1 else 'y'} {', '.join(unknown)}; "
                              f"valid: {', '.join(CATEGORIES)}")
        self.executor = PickExecutor(cell.model, cell.data, cell.robot, T_world_base=cell.T_world_base)
        check_bins_reachable(cell)
        planner.calibrate(cell)  # a camera planner records the empty belt before the first object comes
        self.summary = EpisodeSummary(planner=planner.name, seed=cell.config.seed, targets=list(self.targets),
                                      conveyor_speed_mps=cell.belt_speed_mps)
        self.state = EpisodeState()
        self.attempt: Attempt | None = None
        self.pending: list[Attempt] = []
        self.events: list[dict] = []
        self._events_file = open(events_path, "w") if events_path else None
        self._next_plan_s = 0.0
        self._spawned = 0
        self._step_count = 0
        self._pad_geoms = {cell.model.geom(n).id for n in cell.robot.pad_geoms}
        self._is_hand_geom = np.zeros(cell.model.ngeom, dtype=bool)  # by geom id: the palm's and fingers'
        self._is_hand_geom[[cell.model.geom(n).id for n in cell.robot.collision_geoms]] = True
        self._static_geoms = {g for g in range(cell.model.ngeom) if cell.model.geom_bodyid[g] == 0}
        self._wall_start = time.perf_counter()
        self.on_step = None
        """Optional callback(data) after every physics step (a recorder, a viewer)."""
        self.last_plan: PlanOutput | None = None
        """The latest planner output (for the viewer's overlays)."""

    # --- bookkeeping ----------------------------------------------------------------------------
    def _log(self, attempt: Attempt) -> None:
        ev = {"time_s": round(attempt.t_start_s, 4), "object_id": attempt.object_id, "category": attempt.category,
              "true_category": attempt.true_category,
              "grasp": attempt.grasp.to_dict(), "bin": attempt.bin_name, "outcome": attempt.outcome,
              "reason": attempt.reason, "cycle_s": round(attempt.t_end_s - attempt.t_start_s, 4)}
        if attempt.landed_at is not None:
            ev["landed_at_m"] = attempt.landed_at
        self.events.append(ev)
        if self._events_file:
            self._events_file.write(json.dumps(ev) + "\n")
            self._events_file.flush()

    def _fail(self, attempt: Attempt, reason: str) -> None:
        attempt.outcome, attempt.reason = "failure", reason
        self.summary.failures[reason] += 1

    def _observe_objects(self) -> None:
        for s in self.cell.pool.active_slots():
            pos, _ = self.cell.pool.pose(self.cell.data, s)
            if self.cell.in_view(pos):
                self.state.seen.add(s.instance_id)
                if s.category in self.targets:
                    self.state.targets_seen.add(s.instance_id)

    # --- planning -------------------------------------------------------------------------------
    def _identify(self, grasps: list[WorldGrasp]) -> list[WorldGrasp]:
        """The referee: which object each grasp of a planner that does not know identities is on (the
        instance under its image centre at planning time), so that outcomes are counted per object."""
        if all(g.object_id >= 0 for g in grasps):
            return grasps
        instance, _ = self.cell.camera.render_segmentation(self.cell.data)
        h, w = instance.shape
        out = []
        for g in grasps:
            if g.object_id < 0:
                uv = g.image_rect[:2] if g.image_rect is not None else g.info.get("image_uv_px")
                if uv is not None:
                    # Under the centre; if that is background (the hole of a tape roll), the object most
                    # seen between the jaws.
                    half = 0.25 * float(g.image_rect[3]) if g.image_rect is not None else 3.0
                    u, v = (int(np.clip(round(float(c)), 0, n - 1)) for c, n in zip(uv, (w, h)))
                    r = max(int(round(half)), 3)
                    window = instance[max(v - r, 0):v + r + 1, max(u - r, 0):u + r + 1]
                    ids = window[window >= 0]
                    oid = int(instance[v, u]) if instance[v, u] >= 0 else (int(np.bincount(ids).argmax()) if ids.size else -1)
                    g = replace(g, object_id=oid)
            out.append(g)
        return out

    def _try_start_pick(self) -> None:
        cell = self.cell
        out = self.planner.plan(cell, targets=self.targets)
        self.last_plan = out
        self.state.planner_ms.append(sum(out.timing_ms.values()))
        for k, v in out.timing_ms.items():
            self.state.timing.setdefault(k, []).append(v)
        for g in self._identify(out.grasps):
            if g.object_id >= 0 and g.object_id in self.state.done_ids:
                continue
            if "no_grasp" in g.info or g.category not in self.targets:
                self.state.last_skip[g.object_id] = "no_grasp"
                continue
            request, bin_name = pick_request(cell, g)
            try:
                plan = self.executor.plan(request, now_s=cell.time_s)
            except PickPlanningError:
                self.state.last_skip[g.object_id] = "unreachable"
                continue
            self.executor.start(plan)
            slot = cell.pool.slot_of_instance(g.object_id) if g.object_id >= 0 else None
            self.attempt = Attempt(g.object_id, g.category, g, plan, bin_name, cell.time_s,
                                   body_id=slot.body_id if slot is not None else -1,
                                   true_category=slot.category if slot is not None else None)
            if g.object_id >= 0:
                self.state.done_ids.add(g.object_id)
            self.summary.attempts += 1
            return
        self._next_plan_s = cell.time_s + self.planner.replan_period_s

    def _clear_hooked_objects(self) -> None:
        """Between picks nothing should touch the hand. An object hooked on a finger (a tub or a tape
        roll threaded onto it) would spoil every later grasp: an operator takes it off, and the summary
        counts it under `interventions`."""
        pending = {a.object_id for a in self.pending}
        hooked = self._bodies_touching_hand()
        for slot in self.cell.pool.active_slots():
            if slot.body_id in hooked and slot.instance_id not in pending:
                self.summary.interventions += 1
                self.state.done_ids.add(slot.instance_id)
                self.cell.park(slot)

    # --- attempt monitoring ---------------------------------------------------------------------
    def _bodies_touching_hand(self) -> set[int]:
        """Ids of the bodies (the world is 0) that the palm or a finger touches now."""
        m, d = self.cell.model, self.cell.data
        geom1, geom2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        hand1, hand2 = self._is_hand_geom[geom1], self._is_hand_geom[geom2]
        others = np.concatenate([geom2[hand1 & ~hand2], geom1[hand2 & ~hand1]])
        return set(m.geom_bodyid[others].tolist())

    def _monitor(self) -> None:
        a = self.attempt
        cell, plan, t = self.cell, self.attempt.plan, self.cell.time_s
        body = a.body_id
        if plan.t_start <= t <= plan.t_lifted and body >= 0 and self._bodies_touching_hand() - {body}:
            a.collision = True  # the hand touches something other than its target
        if a.held is None and t >= plan.t_closed and not a.touched_at_close and body >= 0:
            a.touched_at_close = any(pad_contacts(cell.model, cell.data, cell.robot, body))
        if a.held is None and t >= plan.t_lifted + HOLD_CHECK_AFTER_LIFT_S:
            left, right = pad_contacts(cell.model, cell.data, cell.robot, body) if body >= 0 else (False, False)
            a.held = bool(left and right)
            if a.held:
                self.summary.grasp_successes += 1
            else:
                self._fail(a, "collision" if a.collision else ("slipped" if a.touched_at_close else "missed"))
        if not self.executor.busy:
            a.t_end_s = t
            self.state.cycles_s.append(a.t_end_s - a.t_start_s)
            if a.held is None:  # the plan ended before the hold check (a very short transport)
                a.held = False
                self._fail(a, "missed")
            self.attempt = None
            if a.held:
                self.pending.append(a)
            else:
                self._log(a)

    def _check_bins(self) -> None:
        """Where did released objects land? Count them and take them out of the cell."""
        cell, t = self.cell, self.cell.time_s
        for a in list(self.pending):
            if t < a.t_end_s + BIN_CHECK_AFTER_RELEASE_S:
                continue
            self.pending.remove(a)
            slot = cell.pool.slot_of_instance(a.object_id) if a.object_id >= 0 else None
            landed = None
            if slot is not None:
                pos, _ = cell.pool.pose(cell.data, slot)
                landed = next((name for name, b in cell.bins.items() if name != RESIDUE_BIN and b.inside(pos)), None)
                cell.park(slot)
            if landed is None:
                a.landed_at = None if slot is None else [round(float(x), 3) for x in pos]
                self._fail(a, "dropped")
            else:
                self.summary.placed += 1
                correct = a.true_category is not None and cell.config.bins.bin_for_category(a.true_category) == landed
                if correct:
                    self.summary.sorted_correct += 1
                    a.outcome, a.reason = "sorted", None
                else:
                    self._fail(a, "wrong_bin")
            self._log(a)

    # --- loop -----------------------------------------------------------------------------------
    def finished(self) -> bool:
        cfg, cell = self.config, self.cell
        if cell.time_s >= cfg.max_sim_s:
            return True
        if cfg.duration_s is not None and cell.time_s >= cfg.duration_s:
            return self.attempt is None and not self.pending
        if cfg.objects is not None:
            return (self._spawned >= cfg.objects and not cell.pool.active_slots()
                    and self.attempt is None and not self.pending)
        return False

    def _may_spawn(self) -> bool:
        cfg = self.config
        if cfg.objects is not None and self._spawned >= cfg.objects:
            return False
        return cfg.duration_s is None or self.cell.time_s < cfg.duration_s

    def step(self) -> None:
        """One physics step of the whole cell."""
        cell = self.cell
        if self._may_spawn() and cell.spawn_stream() is not None:
            self._spawned += 1
        if self.attempt is None and cell.time_s >= self._next_plan_s:
            self._observe_objects()
            self._clear_hooked_objects()
            self._try_start_pick()
        self.executor.update()
        mujoco.mj_step(cell.model, cell.data)
        if self.attempt is not None:
            self._monitor()
        if self.pending:
            self._check_bins()
        self._step_count += 1
        if self.on_step is not None:
            self.on_step(cell.data)
        if self._step_count % 25 == 0:  # every 50 ms: who is in view, who fell off
            self._observe_objects()
            keep = {a.object_id for a in self.pending} | ({self.attempt.object_id} if self.attempt else set())
            for gone in cell.remove_fallen(keep_ids=keep):
                oid = gone.instance_id
                if oid in self.state.targets_seen and oid not in self.state.done_ids:
                    self.summary.failures[self.state.last_skip.get(oid, "timeout")] += 1

    def run(self, *, progress: bool = True) -> EpisodeSummary:
        cfg = self.config
        total = cfg.duration_s if cfg.duration_s is not None else None
        bar = tqdm(total=total if total else cfg.objects, unit="s" if total else "obj", disable=not progress,
                   desc=f"episode ({self.planner.name})", leave=False)
        last = 0
        while not self.finished():
            self.step()
            now = int(self.cell.time_s) if total else self._left_count()
            if now != last:
                bar.update(now - last)
                last = now
        bar.close()
        return self.close()

    @property
    def objects_spawned(self) -> int:
        """Objects that have entered the belt so far."""
        return self._spawned

    def _left_count(self) -> int:
        return self._spawned - len(self.cell.pool.active_slots())

    def close(self) -> EpisodeSummary:
        s = self.summary
        s.objects_seen = len(self.state.seen)
        s.targets_seen = len(self.state.targets_seen)
        s.objects_spawned = self._spawned
        s.sim_seconds = self.cell.time_s
        s.wall_seconds = time.perf_counter() - self._wall_start
        s.timing_ms_median = {k: float(np.median(v)) for k, v in self.state.timing.items()}
        s.finish(planner_ms=self.state.planner_ms, cycles_s=self.state.cycles_s)
        if self._events_file:
            self._events_file.close()
            self._events_file = None
        return s
