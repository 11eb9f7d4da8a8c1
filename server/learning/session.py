"""The learning wizard in the service (§4.4.4): its recorder, its trainer and, in the simulator, the
hand that puts the robot on the next terrain.

:class:`LearningSession` wraps the pure :class:`control.learning.LearningWizard` with the files:
every round of collection is its own crash-safe dataset file (``server.terrain.dataset``), named
``learn-<UTC time>-r<round>-<terrain>.jsonl`` in the session's directory, the validation walk's in
its ``validation/`` subdirectory (so ``hexroad terrain train DIR`` does not train on them and
``hexroad terrain eval MODEL DIR/validation`` re-scores them); ``repeat()`` renames the round's
file to ``….jsonl.discarded`` (kept, not read by training: nothing recorded is deleted).
Training reads the session's kept rounds (the directory is also an ordinary dataset:
``hexroad terrain train DIR`` retrains it by hand) and writes ``terrain_model.skops``
(``terrain_model-<time>.skops`` if the directory has one already) with its 2-fold report beside it;
with a validation walk it chooses the kernel on it first (``training.train_validated``), writes
the validation report (``….validation.txt``/``.png``) and keeps the model for review: it is
loaded when the user accepts it.

Every method is thread-safe: REST and dashboard requests come from their threads, cycles from
the gait loop, training runs in a thread of its own.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from control.learning import LearningError, LearningPlan, LearningState, LearningWizard, search_mode_for
from perception.records import GaitCycle
from perception.terrain.classes import ClassMap
from perception.terrain.classifier import MIN_CYCLES_PER_CLASS, TerrainModel
from server.config.settings import Settings
from server.learning.sources import VALIDATION_DIR, EarlierData
from server.terrain.dataset import DatasetWriter, _fsync_dir
from server.terrain.training import TrainResult, save_result, train_dataset, train_validated

MODEL_NAME = "terrain_model.skops"
#: The user's steps (REST ``POST /api/learning/{action}``, the dashboard's buttons).
LEARNING_ACTIONS: tuple[str, ...] = ("place", "placed", "repeat", "more", "next", "train", "accept", "cancel")
DISCARDED_SUFFIX = ".discarded"


class LearningSession:
    """One run of the wizard: plan, directory, the round being written, the training result."""

    def __init__(
        self,
        plan: LearningPlan,
        out_dir: str | Path,
        *,
        world: str,
        class_map: ClassMap | None = None,
        earlier: EarlierData | None = None,
    ) -> None:
        self.class_map = class_map or ClassMap()
        #: rounds of an earlier session and merged datasets, trained on with this session's (server/learning/sources.py)
        self.earlier = earlier or EarlierData()
        #: the path-search mode (Alg. 4.4) that keeps the robot on each terrain (semi-autonomous
        #: drive); every label must map to a generic class (Table 5.1)
        self.search_modes = {t: search_mode_for(t, self.class_map) for t in plan.terrains}
        if plan.cycles < MIN_CYCLES_PER_CLASS:
            raise LearningError(
                f"cycles: at least {MIN_CYCLES_PER_CLASS} per terrain are needed to train, got {plan.cycles}"
            )
        self.out_dir = Path(out_dir)
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise LearningError(f"out: cannot create {self.out_dir}: {e.strerror}") from None
        if not os.access(self.out_dir, os.W_OK):
            raise LearningError(f"out: {self.out_dir} is not writable")
        self.plan = plan
        self.world = world
        self.wizard = LearningWizard(plan)
        self.stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
        self.model_path = self.out_dir / MODEL_NAME
        if self.model_path.exists():  # a directory used before: its model is not overwritten
            self.model_path = self.out_dir / f"{Path(MODEL_NAME).stem}-{self.stamp}.skops"
        self.files: list[str] = []
        self.result: dict[str, Any] = {}
        self._writer: DatasetWriter | None = None
        self.truth = [0, 0]  # this round: cycles on the named terrain by ground truth, cycles with truth
        self._round_path: Path | None = None
        self._round_t0: float | None = None  # clock time the round's first recorded cycle started
        self.eta_s: float | None = None  # the round's time left [s], from its recorded cycles so far
        self.model: TerrainModel | None = None  # trained, waiting in review to be accepted
        self._lock = threading.RLock()  # the wizard's state
        self._io = threading.Lock()  # the round's file
        self._view_key: tuple = ()
        self._view: dict = {}

    # -- the user's steps (any thread) -------------------------------------------------------------
    def placed(self) -> None:
        with self._lock:
            if self.wizard.state is not LearningState.PLACE:
                self.wizard.placed()  # raises, naming the state
            # the round's file first: if it cannot be made the wizard stays in place, robot standing
            session = f"learn-{self.stamp}-r{self.wizard.round + 1:02d}-{self.wizard.terrain}"
            where = self.out_dir / VALIDATION_DIR if self.wizard.validating else self.out_dir
            try:
                writer = DatasetWriter(where, world=self.world, session=session)
            except OSError as e:
                raise LearningError(f"out: cannot create the round's file in {self.out_dir}: {e}") from None
            self.wizard.placed()
            self._writer = writer
            self.truth = [0, 0]
            self._round_t0, self.eta_s = None, None
            self._round_path = writer.path
            self.files.append(str(writer.path))

    def repeat(self) -> None:
        with self._lock:
            if self.wizard.state is not LearningState.ASK:
                self.wizard.repeat()  # raises, naming the state
            self._set_aside("repeat")
            self.wizard.repeat()
            self._round_path = None

    def interrupt(self, reason: str) -> bool:
        """The robot faulted while a round was collected (server/robot/sim/faults.py): close the
        round's file, set it aside as :meth:`repeat` does, and ask the user to place the robot again.
        False (nothing done) when no round is being collected."""
        with self._lock:
            if not self.wizard.walking:
                return False
            self._close_writer()
            try:
                self._set_aside("interrupt")
            except LearningError as e:  # the file stays where it was, still a dataset of the round
                reason = f"{reason} ({e})"
            self.wizard.interrupt(reason)
            self._round_path = None
            return True

    def _set_aside(self, what: str) -> None:
        """Rename the round's file to its discarded name (first: a failed rename changes nothing)."""
        path = self._round_path
        if path is None or not path.exists():
            return
        aside = path.with_name(path.name + DISCARDED_SUFFIX)
        try:
            os.replace(path, aside)
        except OSError as e:
            raise LearningError(f"{what}: cannot set {path} aside: {e}") from None
        _fsync_dir(path.parent)
        self.files[self.files.index(str(path))] = str(aside)

    def more(self) -> None:
        with self._lock:
            self.wizard.more()
            self._round_path = None

    def next(self) -> None:
        with self._lock:
            self.wizard.next()
            self._round_path = None

    def cancel(self) -> None:
        with self._lock:
            self.wizard.cancel()
            self._close_writer()

    def start_training(self) -> None:
        with self._lock:
            self.wizard.train()

    def accept(self, confirm: bool = False) -> TerrainModel:
        """The reviewed model, to load (below the minimum validation accuracy only with ``confirm``)."""
        with self._lock:
            self.wizard.accept(confirm)  # raises, naming the state or the accuracy
            assert self.model is not None
            return self.model

    # -- the gait loop -----------------------------------------------------------------------------
    @property
    def walking(self) -> bool:
        with self._lock:
            return self.wizard.walking

    def record(self, cycle: GaitCycle, meta: dict | None = None) -> bool:
        """Write one straight cycle of the terrain being collected; False when not collecting."""
        with self._lock:
            if not self.wizard.walking or self._writer is None:
                return False
            writer, label = self._writer, self.wizard.terrain
        with self._io:  # the fsync'ed write holds only the file's lock: view() never waits on a disk
            if writer.closed:  # closed by a cancel in between: nothing to write to
                return False
            writer.write(cycle, label, meta=meta)
        with self._lock:
            if writer is not self._writer or not self.wizard.walking:
                return True  # cancelled meanwhile: the line is written, the wizard has moved on
            if self._round_t0 is None:
                self._round_t0 = cycle.t_start
            truth = (meta or {}).get("true_sub_terrain")
            if truth is not None:  # the simulator knows: how many cycles were on the terrain named
                self.truth[0] += truth == self.wizard.terrain
                self.truth[1] += 1
            self.wizard.recorded()
            w = self.wizard
            per = (cycle.t_end - self._round_t0) / max(w.in_round, 1)  # every cycle walked, recorded or not
            self.eta_s = round(per * (w.round_cycles - w.in_round), 1) if w.walking else 0.0
            if w.walking:
                w.message = w.message.removesuffix("; wait") + f" (about {self.eta_s:.0f} s left); wait"
            if not self.wizard.walking and self.truth[1]:
                self.wizard.message += (
                    f" (sim ground truth: {self.truth[0]} of {self.truth[1]} cycles on {self.wizard.terrain})"
                )
            if not self.wizard.walking:
                self._close_writer()
            return True

    # -- training (its own thread) -----------------------------------------------------------------
    def train_blocking(self, settings: Settings) -> TerrainModel | None:
        """Fit and save the model from every kept round (with a validation walk: the kernel chosen
        on it, the model then waits in review); the wizard ends done, review or failed (data kept)."""
        meta: dict[str, dict[str, Any]] = {
            "learning": {"drive": self.plan.drive, "terrains": list(self.plan.terrains), "world": self.world}
        }
        kept = [f for f in self.files if f.endswith(".jsonl") and Path(f).exists()]
        val_dir = str(self.out_dir / VALIDATION_DIR)
        mine_train = [f for f in kept if str(Path(f).parent) != val_dir]
        mine_val = [f for f in kept if str(Path(f).parent) == val_dir]
        train_files = list(dict.fromkeys(self.earlier.train_files + mine_train))  # extend into the same directory
        val_files = list(dict.fromkeys(self.earlier.val_files + mine_val))
        if self.earlier.train_files or self.earlier.val_files:
            meta["learning"]["earlier"] = self.earlier.view()

        def progress(text: str) -> None:
            with self._lock:
                self.wizard.message = f"training: {text}; wait"

        try:
            res: TrainResult
            if self.plan.validate:
                res = train_validated(
                    train_files,
                    val_files,
                    settings,
                    class_map=self.class_map,
                    cv=2,
                    metadata=meta,
                    drive=self.plan.drive,
                    progress=progress,
                )
            else:
                res = train_dataset(
                    train_files, settings, class_map=self.class_map, cv=2, metadata=meta, drive=self.plan.drive
                )
            save_result(res, self.model_path)
        except Exception as e:
            with self._lock:
                self.wizard.trained(False, f"training failed: {e}")
                self.result = {"error": f"{type(e).__name__}: {e}"}
            return None
        acc = res.report.accuracy if res.report else float("nan")
        summary = f"model {self.model_path.name}: 2-fold CV {acc:.1%} on {res.n_cycles} cycles"
        result: dict[str, Any] = {
            "model": str(self.model_path),
            "n_cycles": res.n_cycles,
            "cv_accuracy": acc,
            **res.files,
        }
        val = None
        if res.validation is not None and res.choice is not None:
            val = res.validation.accuracy
            result.update(
                validation_accuracy=val,
                validation_sub_accuracy=res.validation.sub_accuracy,
                validation_cycles=res.validation.n_cycles,
                validation_confusion={"labels": res.validation.labels, "confusion": res.validation.confusion},
                svm_gamma=res.choice.gamma,
                svm_c=res.choice.c,
                kernel_grid=res.choice.grid,
            )
            summary += (
                f"; validation walk {val:.1%} on {res.validation.n_cycles} cycles "
                f"(gamma {res.choice.gamma}, C {res.choice.c:g} chosen on it)"
            )
            if (res.model.metadata.get("validation") or {}).get("fitted_on") == "training rounds and validation walk":
                summary += "; the model then fitted on the rounds and the walk"
        else:
            summary += "; loaded"
        result["card"] = res.model.metadata.get("card")
        with self._lock:
            self.result = result
            self.model = res.model
            self.wizard.trained(
                True, summary, validation_accuracy=val, min_accuracy=settings.learning.min_validation_accuracy
            )
        return res.model

    def view(self) -> dict:
        """The session for telemetry (the runtime publishes it every gait tick: rebuilt on change only;
        shared, do not modify)."""
        w = self.wizard
        with self._lock:
            key = (w.state, w.round, w.in_round, w.message, tuple(self.truth), len(self.files), len(self.result))
            if key != self._view_key:
                self._view_key = key
                self._view = {
                    **w.to_dict(),
                    "eta_s": self.eta_s,
                    "round_truth": list(self.truth),
                    "out": str(self.out_dir),
                    "world": self.world,
                    "files": list(self.files),
                    "result": dict(self.result),
                    "earlier": self.earlier.view(),
                }
            return self._view

    def _close_writer(self) -> None:
        if self._writer is not None:
            with self._io:
                self._writer.close()
            self._writer = None


def world_terrains(world: Any) -> dict[str, str]:
    """What a simulated world offers to learn, in walking order: sub-terrain (Table 5.1 naming) ->
    the first ``terrain_collect`` station where it is walked (road, verges, both borders)."""
    return {t: stations[0] for t, stations in _stations(world).items()}


def _stations(world: Any) -> dict[str, tuple[str, ...]]:
    road, left, right = world.spec.road.terrain, world.spec.verge.left, world.spec.verge.right
    table: dict[str, list[str]] = {}
    for terrain, station in ((road, "road"), (left, "left"), (right, "right")):
        table.setdefault(terrain, []).append(station)
    table.setdefault(f"{left}-{road}", []).append("left_off")
    table.setdefault(f"{road}-{right}", []).append("right_off")
    return {t: tuple(v) for t, v in table.items()}


def stations_for(world: Any, label: str) -> tuple[str, ...]:
    """The terrain_collect stations on which a simulated world offers ``label`` (both verges when
    they are the same terrain; LearningError if none)."""
    table = _stations(world)
    if label not in table:
        offered = ", ".join(sorted(table))
        raise LearningError(f"place: {label!r} is not walked in world {world.name} (it offers {offered})")
    return table[label]


def pose_for(world: Any, label: str, cycles: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """A pose (x, y, heading_deg) in a simulated world from which ``cycles`` straight cycles walk on
    ``label``: at a station drawn from those that offer it (either verge when both are ``label``)."""
    from server.terrain.stations import draw_station, station_pose

    stations = stations_for(world, label)
    name = stations[int(rng.integers(len(stations)))] if len(stations) > 1 else stations[0]
    st = draw_station(world, name, rng, walk_m=0.12 * cycles + 0.3)
    return station_pose(world, st)


def default_out_dir(root: str | Path, world: str) -> Path:
    return Path(root) / f"{world}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}"


__all__ = [
    "LEARNING_ACTIONS",
    "LearningSession",
    "LearningState",
    "default_out_dir",
    "pose_for",
    "stations_for",
    "world_terrains",
]
