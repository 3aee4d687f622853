"""The planner node ``msfi_planner`` (executable ``planner``), modelled on Nav2's planner server:
long work behind a service and an action that never block the node, results also published,
parameters declared up front (msfi_ros/params.py, config/planner.yaml).

- in ``targets/tle`` (TargetTleArray, reliable + transient local): merged into the catalogue by id;
  a newer TLE epoch replaces an older one; a malformed TLE is rejected with a warning naming its id
  and the problem, the rest of the batch is accepted.
- in ``sun_vector`` (Vector3Stamped): Earth-to-Sun unit vector in GCRF at its stamp; the plan's sun
  model is anchored to the latest one (msfi_core.astro.sun.AnchoredSun); a zero, non-unit or non-finite
  vector is rejected with a warning. None received: the analytic ephemeris, said in the response.
- service and action ``plan_inspection``: one plan at a time, in a worker process; a request while
  a plan runs gets BUSY at once. The action sends feedback every generation; cancel stops within
  one generation and returns the best plan so far (CANCELED).
- out ``impulse_schedule`` (ImpulseSchedule) and ``trajectory`` (nav_msgs/Path), transient local.
- every request writes one MCAP file in ``record_directory`` (msfi_ros/recorder.py).
"""
from __future__ import annotations

import math
import multiprocessing as mp
import os
import queue
import signal
import sys
import threading
import time
from datetime import datetime, timezone
from pathlib import Path as FsPath

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import GoalEvent
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Header
from visualization_msgs.msg import MarkerArray

from msfi_core.astro.sun import sun_direction
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import TleError
from msfi_core.jit import use_kernels
from msfi_core.model.scenario import ScenarioError, scenario_from_dict
from msfi_core.plans.scene import plan_scene
from msfi_core.plans.trajectory import sample_plan
from msfi_core.search.base import estimate_seconds
from msfi_core.search.runs import resolve_seed
from msfi_msgs.action import PlanInspection as PlanAction
from msfi_msgs.msg import ImpulseSchedule, TargetTleArray
from msfi_msgs.srv import PlanInspection

from . import answer, convert, inputs
from .diagnostics import Health, diagnostics
from .markers import scene_markers
from .params import PARAMETERS, check_parameter
from .qos import LATCHED, SERVICE, STREAM, tle_input
from .throttle import Throttle, held_note
from .recorder import RunRecorder
from .worker import Job, Outcome, SunAnchor, run_job

CODES = PlanInspection.Response
CODE_NAMES = {getattr(CODES, n): n for n in ("SUCCESS", "INVALID_REQUEST", "UNKNOWN_TARGET", "BUSY",
                                             "NO_FEASIBLE_PLAN", "CANCELED", "INTERNAL_ERROR")}
JD_UNIX0 = 2440587.5         # the Julian date of 1970-01-01T00:00Z
MAX_NAMED_REJECTIONS = 5     # rejected TLEs named in the log per batch (the rest counted)
T_REQUEST, T_FEEDBACK, T_RESPONSE = "plan_inspection/request", "plan_inspection/feedback", "plan_inspection/response"
UNIT_TOL = 1e-3
SHUTDOWN_WAIT_S = 30.0       # longest wait for running plans at shutdown (cancel acts within ~0.1 s)
RESULT_GRACE_S = 1.0         # spinning after the last plan, so action clients get their results
#: seconds kept from a request's time limit for what follows the worker's plan: the trajectory, the
#: markers, the CCSDS products, publishing and the run log (the limit is the caller's wall time)
ANSWER_AFTER_S = 1.5


def _descriptor(name, default, desc, rng):
    d = ParameterDescriptor(description=desc)
    if rng is not None:
        lo, hi = rng
        if isinstance(default, bool):
            pass
        elif isinstance(default, int):
            d.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
        else:
            d.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi))]
    return d


class PlannerBase:
    """The planner's behaviour, shared by the plain node (PlannerNode: everything live from the
    start) and the managed one (msfi_ros/lifecycle.py: live between activate and deactivate). The
    class that mixes it in is a Node; it calls _setup() once, then _open() / _close() around the
    time its interfaces exist."""

    def _setup(self) -> None:
        """Parameters, state and the worker's process context (no graph interfaces yet)."""
        for name, (default, desc, rng) in PARAMETERS.items():
            self.declare_parameter(name, default, _descriptor(name, default, desc, rng))
        self.catalogue: dict = {}
        self._epochs: dict[str, float] = {}
        self.sun_vector: Vector3Stamped | None = None
        self._data_lock = threading.Lock()
        self._busy = threading.Lock()
        self._stopping = threading.Event()
        self._halt = threading.Event()        # the running plan is to stop (shutdown, deactivate)
        self._active = True                   # plan requests taken (a managed node: while active)
        self._inflight = 0
        self._inflight_cv = threading.Condition()
        self._runs = 0
        self._opened: list = []
        self._action = None
        self.health = Health()
        self.health.middleware = inputs.middleware_note()
        self._health_lock = threading.Lock()
        self._throttle = Throttle(1.0)         # the targets/tle callback's log lines
        self._inbox: inputs.Inbox | None = None
        self._merger: threading.Thread | None = None
        self._freed_at = 0.0                   # the last release_memory()
        inputs.fix_mmap_threshold()            # large messages unmapped when freed (inputs.py)
        held = int(self.get_parameter(inputs.READER_SAMPLES_PARAM).value)
        if inputs.ACTIVE_PROFILE is not None and held != inputs.ACTIVE_PROFILE[1]:
            self.get_logger().warning(f"{inputs.READER_SAMPLES_PARAM} is {held}, but the middleware was started "
                                      f"with {inputs.ACTIVE_PROFILE[1]} (it is read at process start, from the "
                                      "command line and params files)")
        self.add_on_set_parameters_callback(self._check_parameters)
        if not self.get_parameter("record_directory").value.strip():
            self.get_logger().error("record_directory is empty: using the default "
                                    f"{PARAMETERS['record_directory'][0]}")
            self.set_parameters([Parameter("record_directory", value=PARAMETERS["record_directory"][0])])
        # the worker processes inherit this: generic kernels give the same plan on every CPU
        self.kernels = {"numba_cpu_name": use_kernels(bool(self.get_parameter("portable_kernels").value))}
        self._ctx = mp.get_context("spawn")
        self._subs_group = MutuallyExclusiveCallbackGroup()
        self._work_group = ReentrantCallbackGroup()

    def _publisher(self, msg_type, name, qos):
        """A result publisher: a plain one here; a lifecycle one in the managed node."""
        return self.create_publisher(msg_type, name, qos)

    def _open(self) -> None:
        """The graph interfaces: subscriptions, result publishers, service, action, diagnostics."""
        subs, work = self._subs_group, self._work_group
        # both inputs taken serialized and weighed before they are read (msfi_ros/inputs.py); the
        # TLE batches that pass are merged by a thread of their own, so the reader's queue empties
        self._inbox = inputs.Inbox(int(self.get_parameter("tle_queue_bytes").value))
        self._merger = threading.Thread(target=self._merge_loop, args=(self._inbox,), name="tle-merge", daemon=True)
        self._merger.start()
        self._opened = [
            self.create_subscription(TargetTleArray, "targets/tle", self._on_tle_bytes,
                                     tle_input(int(self.get_parameter("tle_queue_depth").value)), callback_group=subs,
                                     raw=True),
            self.create_subscription(Vector3Stamped, "sun_vector", self._on_sun_bytes, STREAM, callback_group=subs,
                                     raw=True)]
        self.schedule_pub = self._publisher(ImpulseSchedule, "impulse_schedule", LATCHED)
        self.path_pub = self._publisher(Path, "trajectory", LATCHED)
        self.markers_pub = self._publisher(MarkerArray, "plan_markers", LATCHED)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._opened += [self.schedule_pub, self.path_pub, self.markers_pub, self.diagnostics_pub,
                         self.create_timer(1.0, self._publish_diagnostics, callback_group=subs)]
        # deep service queues: a burst of calls is answered (BUSY is an answer), none dropped
        self._opened.append(self.create_service(PlanInspection, "plan_inspection", self._on_service,
                                                qos_profile=SERVICE, callback_group=work))
        self._action = ActionServer(self, PlanAction, "plan_inspection", execute_callback=self._on_goal,
                                    goal_callback=lambda _: GoalResponse.ACCEPT,
                                    cancel_callback=lambda _: CancelResponse.ACCEPT, callback_group=work,
                                    goal_service_qos_profile=SERVICE, result_service_qos_profile=SERVICE,
                                    cancel_service_qos_profile=SERVICE)

    def _close(self) -> None:
        """Every interface _open made, destroyed (the catalogue and parameters are kept)."""
        if self._action is not None:
            self._action.destroy()
            self._action = None
        for entity in reversed(self._opened):
            kind = type(entity).__name__
            if kind == "Subscription":
                self.destroy_subscription(entity)
            elif kind == "Service":
                self.destroy_service(entity)
            elif kind == "Timer":
                self.destroy_timer(entity)
            elif kind == "LifecyclePublisher":
                self.destroy_lifecycle_publisher(entity)
            else:
                self.destroy_publisher(entity)
        self._opened = []
        if self._inbox is not None:
            self._inbox.close()
            self._merger.join(timeout=30)
            self._inbox = self._merger = None

    def wait_idle(self, limit_s: float) -> bool:
        """Wait (from a thread that is not a plan's) until no plan callback runs; False on timeout."""
        end = time.monotonic() + limit_s
        while self.in_flight() > 0 and time.monotonic() < end:
            time.sleep(0.05)
        return self.in_flight() == 0


    def _say_ready(self) -> None:
        self._ready_timer.cancel()
        self.destroy_timer(self._ready_timer)
        self.get_logger().info("msfi_planner ready")

    def _publish_diagnostics(self) -> None:
        with self._data_lock:
            epochs = [(jd - JD_UNIX0) * 86400.0 for jd in self._epochs.values()]
        p = self.params()
        with self._health_lock:
            self.health.tle_epochs_unix = epochs
            msg = diagnostics(self.health, self.get_clock().now().to_msg(), deadline_s=float(p["service_deadline"]),
                              tle_warn_s=float(p["tle_age_warn"]), tle_error_s=float(p["tle_age_error"]))
        try:
            self.diagnostics_pub.publish(msg)
        except Exception as exc:           # noqa: BLE001 - the context may be shutting down
            self.get_logger().debug(f"could not publish diagnostics: {exc}")

    def _note(self, **changes) -> None:
        """Health fields changed together (the diagnostics timer reads them under the same lock)."""
        with self._health_lock:
            for k, v in changes.items():
                setattr(self.health, k, v)

    # ---- inputs --------------------------------------------------------------------------------
    def _drop(self, topic: str, size: int, reason: str, refused: bool = False) -> None:
        """An input dropped unread (or a request refused for its size): counted, said in one line a
        second, WARN on /diagnostics."""
        with self._health_lock:
            self.health.dropped.add(size, f"{topic}: {reason}")
            self.health.last_drop = time.time()
        what = "refused a plan request" if refused else f"dropped a {topic} message unread"
        if (held := self._throttle.due("dropped", 1)) is not None:
            self.get_logger().warning(f"{what}: {reason}" + held_note(held, "dropped"))
        self._free_later(size)

    def _free_later(self, size: int) -> None:
        """After large messages, freed heap handed back (at most once a second)."""
        now = time.monotonic()
        if size >= 1 << 20 and now - self._freed_at > 1.0:
            self._freed_at = now
            inputs.release_memory()

    def _on_tle_bytes(self, raw: bytes) -> None:
        """A serialized TargetTleArray: weighed (inputs.weigh_tle_message), then queued for the merge."""
        reason = inputs.weigh_tle_message(raw, int(self.get_parameter("tle_max_message_bytes").value))
        inbox = self._inbox
        if reason is None and inbox is not None and not inbox.put(raw):
            reason = (f"{len(raw):,} bytes while {inbox.held_bytes():,} wait to be merged "
                      f"(tle_queue_bytes = {inbox.max_bytes:,})")
        if reason is not None:
            self._drop("targets/tle", len(raw), reason)

    def _merge_loop(self, inbox: inputs.Inbox) -> None:
        """The merge thread: each queued batch read and merged, in the order it came."""
        while (raw := inbox.get()) is not None:
            size = len(raw)
            try:
                msg = deserialize_message(raw, TargetTleArray)
                del raw
                self._on_tles(msg)
                del msg
            except Exception as exc:       # noqa: BLE001 - a bad batch must not end the merge thread
                self._drop("targets/tle", size, f"could not be read ({exc})")
            self._free_later(size)

    def _on_sun_bytes(self, raw: bytes) -> None:
        if len(raw) > inputs.SUN_MAX_BYTES:
            self._drop("sun_vector", len(raw), f"{len(raw):,} bytes, more than {inputs.SUN_MAX_BYTES:,} "
                       f"(a frame_id of at most {inputs.MAX_TEXT_CHARS} characters)")
            return
        try:
            msg = deserialize_message(raw, Vector3Stamped)
        except Exception as exc:           # noqa: BLE001
            self._drop("sun_vector", len(raw), f"could not be read ({exc})")
            return
        self._on_sun(msg)

    def _on_tles(self, msg: TargetTleArray) -> None:
        """Merge a batch: each TLE checked (convert.check_tle), a newer epoch replacing an older one;
        rejections logged once per batch (the first few named); the catalogue bounded by
        max_catalogue (new ids past it are refused, known ids still update)."""
        accepted, rejected, full = 0, [], 0
        limit = int(self.get_parameter("max_catalogue").value)
        for t in msg.targets:
            try:
                tle = convert.check_tle(t)
            except (TleError, ValueError) as exc:
                rejected.append(f"id={t.id[:40]!r}: {exc}")
                continue
            epoch = convert.tle_epoch_jd(tle)
            with self._data_lock:
                if t.id in self._epochs and epoch < self._epochs[t.id]:
                    continue                                   # the newer epoch already held is kept
                if t.id not in self._epochs and len(self._epochs) >= limit:
                    full += 1
                    continue
                self.catalogue[t.id] = t
                self._epochs[t.id] = epoch
            accepted += 1
        with self._health_lock:
            self.health.tle_messages += 1
            self.health.tles_accepted += accepted
            self.health.tles_rejected += len(rejected) + full
        # at most one line a second each (Throttle: rclpy's own throttle costs 0.9 ms a call): a
        # flood of bad batches must not flood the log; the diagnostics count every TLE rejected
        log = self.get_logger()
        if rejected and (held := self._throttle.due("rejected", len(rejected))) is not None:
            more = f" and {len(rejected) - MAX_NAMED_REJECTIONS} more" if len(rejected) > MAX_NAMED_REJECTIONS else ""
            log.warning(f"rejected {len(rejected)} TLE(s): " + "; ".join(rejected[:MAX_NAMED_REJECTIONS]) + more
                        + held_note(held, "rejected"))
        if full and (held := self._throttle.due("full", full)) is not None:
            log.warning(f"catalogue full (max_catalogue = {limit}): {full} new id(s) refused"
                        + held_note(held, "refused"))
        if accepted and (held := self._throttle.due("accepted", accepted)) is not None:
            log.info(f"catalogue: {accepted} of {len(msg.targets)} TLEs accepted, {len(self.catalogue)} targets known"
                     + held_note(held, "accepted"))

    def _on_sun(self, msg: Vector3Stamped) -> None:
        v = (msg.vector.x, msg.vector.y, msg.vector.z)
        n = math.sqrt(sum(x * x for x in v)) if all(math.isfinite(x) for x in v) else math.nan
        if not math.isfinite(n) or abs(n - 1.0) > UNIT_TOL:
            self.get_logger().warning(f"rejected sun_vector {v}: not a finite unit vector (norm {n})")
            return
        if msg.header.frame_id and msg.header.frame_id.lower() != convert.FRAME:
            self.get_logger().warning(f"rejected sun_vector in frame {msg.header.frame_id!r}: expected 'gcrf'")
            return
        with self._data_lock:
            self.sun_vector = msg

    def params(self) -> dict:
        return {name: self.get_parameter(name).value for name in PARAMETERS}

    @staticmethod
    def _check_parameters(params) -> SetParametersResult:
        """Every parameter set is checked against its row (msfi_ros/params.py), bounds included."""
        for p in params:
            why = check_parameter(p.name, p.value)
            if why:
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    # ---- in-flight plan callbacks (the shutdown waits for them) -------------------------------------
    def _enter(self) -> None:
        with self._inflight_cv:
            self._inflight += 1

    def _leave(self) -> None:
        with self._inflight_cv:
            self._inflight -= 1
            self._inflight_cv.notify_all()

    def in_flight(self) -> int:
        with self._inflight_cv:
            return self._inflight

    # ---- service and action ------------------------------------------------------------------------
    def _on_service(self, request, response):
        self._enter()
        try:
            out = self.plan(request, feedback=None, cancelled=lambda: False,
                            deadline_s=float(self.get_parameter("service_deadline").value))
            for k, v in out.items():
                setattr(response, k, v)
            return response
        finally:
            self._leave()

    def _on_goal(self, goal_handle):
        self._enter()
        try:
            goal = goal_handle.request
            request = convert.goal_to_request(goal)

            def feedback(fb):
                goal_handle.publish_feedback(fb)

            out = self.plan(request, feedback=feedback, cancelled=lambda: goal_handle.is_cancel_requested)
            # the action server keeps each goal until its result expires: not its targets
            goal.extra_targets, goal.target_ids, request = [], [], None
            result = PlanAction.Result()
            for k, v in out.items():
                setattr(result, k, v)
            if out["error_code"] == CODES.CANCELED:
                if not goal_handle.is_cancel_requested:
                    # cancelled by the node's shutdown: the goal still ends CANCELED, not ABORTED
                    # (rclpy has no public server-side cancel; this is the event a cancel request sends)
                    goal_handle._update_state(GoalEvent.CANCEL_GOAL)
                goal_handle.canceled()
            elif out["error_code"] in (CODES.SUCCESS, CODES.NO_FEASIBLE_PLAN):
                goal_handle.succeed()
            else:
                goal_handle.abort()
            return result
        finally:
            self._leave()

    def _record_path(self) -> FsPath:
        folder = FsPath(os.path.expanduser(self.get_parameter("record_directory").value))
        self._runs += 1
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S")
        return folder / f"msfi-run-{stamp}-{os.getpid()}-{self._runs:04d}.mcap"

    def topic(self, name: str) -> str:
        """A graph name as recorded in the run logs: fully qualified, as rosbag2 records it."""
        return self.resolve_topic_name(name)

    # ---- the plan path: request -> scenario -> worker -> response, logged around it once -----------
    def plan(self, request, feedback, cancelled, deadline_s: float | None = None) -> dict:
        """The planning path of both interfaces: returns the response fields. The run log gets the
        request once and the response once, whatever the outcome; a log that cannot be written
        never costs the answer: the message says so."""
        received = time.time()              # the request's time limit is the wall time from here
        path = self._record_path()
        log = _RunLog(RunRecorder(path, kernels=self.kernels), self.topic)
        out, logged = None, False
        too_big = self._weigh_request(request)
        if too_big is not None:                 # refused before anything else reads it; logged slim
            out = _response(CODES.INVALID_REQUEST, too_big, path)
            self._note(**self._finish_log(log, inputs.slim_request(request), out, path))
            return out
        try:
            if self._stopping.is_set() or not self._active or not self._busy.acquire(blocking=False):
                why = ("the planner is shutting down" if self._stopping.is_set() else
                       "the planner is not active (lifecycle)" if not self._active
                       else "a plan is already running; try again when it has finished")
                out = _response(CODES.BUSY, why, path)
                return out
            started = time.time()
            self._note(state="planning", plan_started=started)
            try:
                out = self._plan_locked(request, feedback, cancelled, log, path, deadline_s, received)
            except _Refusal as exc:
                out = _response(exc.code, str(exc), path)
            finally:
                # the log finished and the outcome noted in one step, before the next plan may start:
                # /diagnostics never shows a plan counted whose log is not counted yet
                logged = True
                try:
                    health = self._finish_log(log, request, out, path)
                    end = time.time()
                    self._note(state="shutting down" if self._stopping.is_set() else "idle", plan_started=None,
                               last_end=end, last_duration_s=end - started, plans=self.health.plans + 1,
                               last_outcome=CODE_NAMES.get(out["error_code"], "") if out else "INTERNAL_ERROR",
                               last_message=out["message"] if out else "", **health)
                finally:
                    self._busy.release()
            return out
        finally:
            if not logged:
                self._note(**self._finish_log(log, request, out, path))

    def _weigh_request(self, request) -> str | None:
        """None when the request is within max_request_bytes; else the refusal's message (counted on
        /diagnostics like a dropped message)."""
        limit = int(self.get_parameter("max_request_bytes").value)
        size = inputs.request_bytes(request)
        if size <= limit:
            return None
        why = (f"the request holds about {size:,} bytes, more than max_request_bytes = {limit:,} "
               f"({len(request.extra_targets):,} extra_targets, {len(request.target_ids):,} target_ids)")
        self._drop("plan_inspection", size, why, refused=True)
        return why

    def _finish_log(self, log, request, out, path) -> dict:
        """The run log closed with the request and the response; its failure said in the message.
        Returns the run-log fields of the health snapshot."""
        log.finish(request, out)
        failed = log.recorder.error is not None
        if failed and out is not None:
            note = (f"run log FAILED ({log.recorder.error.strerror or log.recorder.error}): {path} is "
                    f"incomplete or missing")
            out["message"] = f"{out['message']}; {note}"
            self.get_logger().error(note)
        return dict(logs_written=self.health.logs_written + (not failed),
                    logs_failed=self.health.logs_failed + failed, last_log_failed=failed,
                    last_log_error=str(log.recorder.error.strerror or log.recorder.error) if failed
                    else self.health.last_log_error)

    def _plan_locked(self, request, feedback, cancelled, log, path, deadline_s=None, received=None) -> dict:
        t_start = time.monotonic()
        params = self.params()
        with self._data_lock:
            catalogue = dict(self.catalogue)
            sun = self.sun_vector
        log.write("targets/tle", TargetTleArray(targets=list(catalogue.values())), LATCHED)
        previous = self._previous_plan(request)
        sc_dict, runs, scenario = self._scenario(request, catalogue, params)
        log.request(request)
        job_sun, sun_note, sun_used = _sun_model(request, sun, scenario)
        log.write("sun_vector", sun_used, STREAM)
        held = {**catalogue, **{t.id: t for t in request.extra_targets}}     # every TLE known to this request
        job = Job(scenario=sc_dict, runs=runs, workers=_workers(params["workers"], runs), sun=job_sun,
                  screen=[(t.id, t.name, t.line1, t.line2) for t in held.values()], previous_plan=previous,
                  started=received, after_s=ANSWER_AFTER_S)
        outcome, deadline_hit = self._run_worker(job, log, feedback, cancelled, t_start, deadline_s)
        if outcome.error is not None:
            if outcome.error == "internal":
                self.get_logger().error(f"plan failed: {outcome.message}\n{outcome.details}")
            code = CODES.INVALID_REQUEST if outcome.error == "invalid" else CODES.INTERNAL_ERROR
            return _response(code, outcome.message, path)
        return self._publish(outcome, request, scenario, params, log, path, sun_note, deadline_hit, deadline_s)

    @staticmethod
    def _previous_plan(request) -> dict | None:
        """A re-target request's plan (previous_plan_json), its remaining targets made the request's
        target_ids; None for a plan request. Refused (_Refusal) when it cannot be read or re-targeted."""
        text = getattr(request, "previous_plan_json", "") or ""
        if not text:
            return None
        import json

        from msfi_core.plans.plan import PlanError, load_plan
        from msfi_core.plans.retarget import RetargetError, remaining_targets
        if len(getattr(request, "extra_servicers", []) or []):
            raise _Refusal(CODES.INVALID_REQUEST, "previous_plan_json: re-target one servicer's plan (no "
                                                  "extra_servicers)")
        try:
            try:
                raw = json.loads(text)
            except (ValueError, RecursionError) as exc:
                raise PlanError(f"not a plan's JSON ({str(exc)[:120]})") from None
            plan = load_plan(raw)
            if plan.get("plans") is not None:
                raise RetargetError("a campaign plan: give the plan_json of one servicer's schedule")
            request.target_ids = remaining_targets(plan, convert.time_to_iso(request.servicer.epoch))
        except (PlanError, RetargetError, ValueError) as exc:
            raise _Refusal(CODES.INVALID_REQUEST, f"previous_plan_json: {str(exc)[:300]}") from None
        return plan

    def _scenario(self, request, catalogue, params):
        """Step 1: the request as a checked scenario (dict, runs, Scenario), its seed fixed so that
        the log replays exactly; refused (_Refusal) when invalid or too costly."""
        try:
            sc_dict = convert.scenario_dict(request, catalogue, params)
            if sc_dict["optimizer"]["seed"] is None:
                sc_dict["optimizer"]["seed"] = resolve_seed(None)
            request.settings.seed = int(sc_dict["optimizer"]["seed"])
            runs = sc_dict.pop("runs")
            scenario = scenario_from_dict(sc_dict)
        except convert.RequestError as exc:
            raise _Refusal(exc.code, str(exc)) from None
        except ScenarioError as exc:
            raise _Refusal(CODES.INVALID_REQUEST, convert.request_words(str(exc))) from None
        estimate = estimate_seconds(scenario.optimizer, len(scenario.targets), runs)
        if estimate > params["max_plan_time"]:
            raise _Refusal(CODES.INVALID_REQUEST,
                           f"the request would run about {estimate:.0f} s, more than max_plan_time = "
                           f"{params['max_plan_time']:g} s: lower population, generations, beam width or runs, "
                           f"or set settings.time_limit")
        return sc_dict, runs, scenario

    def _run_worker(self, job, log, feedback, cancelled, t_start, deadline_s):
        """Step 2: the job in a worker process; its progress forwarded as feedback and logged;
        cancel, shutdown and the deadline stop it. Returns (Outcome, whether the deadline hit)."""
        progress_q, result_q = self._ctx.Queue(), self._ctx.Queue()
        cancel_ev = self._ctx.Event()
        proc = self._ctx.Process(target=run_job, args=(job, progress_q, cancel_ev, result_q), daemon=False)
        proc.start()

        def forward(p):
            fb = PlanAction.Feedback(generation=p.generation, generations=p.generations,
                                     best_total_delta_v=float(p.best_dv_m_s), feasible_fraction=float(p.feasible_fraction),
                                     evaluations=int(p.evaluations), elapsed=float(p.elapsed_s))
            log.write(T_FEEDBACK, fb, STREAM)
            if feedback is not None and not self._stopping.is_set():
                try:
                    feedback(fb)
                except Exception as exc:   # noqa: BLE001 - the context may be shutting down
                    self.get_logger().warning(f"could not send feedback: {exc}")

        def drain(wait):
            """Forward every progress record queued (waiting up to `wait` s for the first)."""
            try:
                forward(progress_q.get(timeout=wait) if wait else progress_q.get_nowait())
                while True:
                    forward(progress_q.get_nowait())
            except (queue.Empty, OSError, ValueError):
                pass

        outcome = None
        deadline_hit = died = False
        try:
            while outcome is None:
                drain(0.1)
                late = deadline_s is not None and time.monotonic() - t_start > deadline_s
                halted = self._stopping.is_set() or self._halt.is_set()
                if (cancelled() or halted or late) and not cancel_ev.is_set():
                    deadline_hit = late and not (cancelled() or halted)
                    cancel_ev.set()
                try:
                    outcome = result_q.get_nowait()
                except queue.Empty:
                    if not proc.is_alive() and result_q.empty():
                        time.sleep(0.2)
                        if result_q.empty():
                            how, died = _exit_text(proc.exitcode), True
                            self._note(worker_exit=how, worker_failed=True)
                            outcome = Outcome(error="internal", message=f"the optimiser process died without "
                                                                        f"answering ({how})")
        finally:
            if outcome is not None and not died:
                self._note(worker_exit="answered", worker_failed=False)
            drain(0)                                           # progress queued before the result
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=5)
        return outcome, deadline_hit

    def _publish(self, outcome, request, scenario, params, log, path, sun_note, deadline_hit, deadline_s) -> dict:
        """Step 3: the plan as schedules and trajectory (the first servicer's published and logged),
        the files beside the run log and the response (msfi_ros/answer.py: one servicer or a campaign)."""
        plan, epoch = outcome.plan, request.servicer.epoch
        ps = answer.parts(plan, scenario, request.servicer.id)
        schedules = answer.schedules(ps, scenario, epoch)
        schedule, first = schedules[0], ps[0]
        trajectory = Path(header=Header(stamp=epoch, frame_id=convert.FRAME))
        if first.plan is not None and first.plan.get("legs"):
            t, r, _ = sample_plan(first.spec.r0, first.spec.v0, first.plan, step_s=float(params["trajectory_step"]))
            trajectory = convert.samples_to_path(t, r, epoch)
        markers = self._markers(ps, scenario, epoch)
        if not self._stopping.is_set():
            try:
                self.schedule_pub.publish(schedule)
                self.path_pub.publish(trajectory)
                if markers is not None:
                    self.markers_pub.publish(markers)
            except Exception as exc:       # noqa: BLE001 - the context may be shutting down
                self.get_logger().warning(f"could not publish the result: {exc}")
        log.write("impulse_schedule", schedule, LATCHED)
        log.write("trajectory", trajectory, LATCHED)
        if markers is not None:
            log.write("plan_markers", markers, LATCHED)
        products, product_note = answer.write_products(plan, ps, path, float(params["export_step"]))
        code, what = answer.outcome_code(outcome, plan, deadline_hit, deadline_s)
        message = f"{what}: {answer.summary(plan)}; {sun_note}{answer.screen_note(plan)}{product_note}"
        if product_note:
            self.get_logger().error(product_note.lstrip("; "))
        self.get_logger().info(message + f"; log {path}")
        return {**_response(code, message, path, schedule, trajectory), **products, "schedules": schedules,
                "campaign_violations": answer.campaign_violations(plan)}

    def _markers(self, ps, scenario, epoch):
        """The plan's scene as a MarkerArray, every servicer's (those after the first with their id
        before each namespace); None for a plan without legs, or if it cannot be drawn: the answer
        never waits on a picture."""
        flying = [(k, p) for k, p in enumerate(ps) if p.plan is not None and p.plan.get("legs")]
        if not flying:
            return None
        try:
            out = MarkerArray()
            for k, p in flying:
                targets = {t.id: t for t in scenario.build_targets(list(p.plan["sequence"]))}
                scene = plan_scene(p.plan, p.spec.r0, p.spec.v0, targets)
                out.markers += scene_markers(scene, epoch, prefix="" if k == 0 else f"{p.id}/",
                                             clear=not out.markers).markers
            return out
        except Exception as exc:           # noqa: BLE001 - a figure must not cost the answer
            self.get_logger().error(f"plan markers not drawn: {exc}")
            return None

    def begin_shutdown(self) -> None:
        """Stop taking plans: a running one is cancelled (its worker stops within a chunk of the
        population) and ends with its log finished and its answer sent."""
        self._stopping.set()
        self._halt.set()
        self._note(state="shutting down")


class PlannerNode(PlannerBase, Node):
    """The plain node (executable ``planner``): every interface live from the start."""

    def __init__(self) -> None:
        Node.__init__(self, "msfi_planner")
        self._setup()
        self._open()
        # "ready" is said from inside the executor, once the node is really serving.
        self._ready_timer = self.create_timer(0.0, self._say_ready, callback_group=self._subs_group)


class _Refusal(Exception):
    """A request answered without planning: `code` is a PlanInspection error code."""

    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code = code


class _RunLog:
    """The run log of one request: messages on fully qualified topics, the request once and the
    response once (finish), in that order around everything else."""

    def __init__(self, recorder: RunRecorder, topic):
        self.recorder, self.topic, self.logged_request = recorder, topic, False

    def write(self, name: str, msg, qos) -> None:
        self.recorder.write(self.topic(name), msg, qos)

    def request(self, request) -> None:
        if not self.logged_request:
            self.logged_request = True
            self.write(T_REQUEST, request, LATCHED)

    def finish(self, request, out: dict | None) -> None:
        try:
            self.request(request)
            if out is not None:
                resp = PlanInspection.Response()
                for k, v in out.items():
                    setattr(resp, k, v)
                self.write(T_RESPONSE, resp, LATCHED)
        finally:
            self.recorder.close()


def _response(code, message, record_path, schedule=None, trajectory=None) -> dict:
    return {"error_code": code, "message": message,
            "schedule": schedule if schedule is not None else ImpulseSchedule(),
            "trajectory": trajectory if trajectory is not None else Path(), "record_path": str(record_path),
            "oem_path": "", "opm_path": "", "plan_path": ""}


def _exit_text(code) -> str:
    """How a worker process ended, from its exit code (negative: the signal that killed it)."""
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


def _workers(param: int, runs: int) -> int:
    """Processes for the runs of a request: the `workers` parameter (0: one per core), at most runs."""
    return max(1, min(runs, param or os.cpu_count() or 1))


def _sun_model(request, sun, scenario):
    """The sun model of a request: (SunAnchor or None, the note for the response, the vector to log)."""
    if sun is not None:
        t_ref = convert.time_seconds(sun.header.stamp) - convert.time_seconds(request.servicer.epoch)
        if sun.header.stamp.sec == 0 and sun.header.stamp.nanosec == 0:
            t_ref = 0.0
        anchor = SunAnchor(t_ref=t_ref, vector=[sun.vector.x, sun.vector.y, sun.vector.z])
        return anchor, "sun: anchored to the latest sun_vector", sun
    s = sun_direction(*MissionClock.from_iso(scenario.epoch).tt(0.0))
    used = Vector3Stamped()
    used.header.stamp = request.servicer.epoch
    used.header.frame_id = convert.FRAME
    used.vector.x, used.vector.y, used.vector.z = (float(x) for x in s)
    return None, "sun: analytic ephemeris (no sun_vector received)", used


def _spin_while(executor, condition, limit_s: float) -> None:
    end = time.monotonic() + limit_s
    while condition() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.05)


def main(args: list[str] | None = None, factory=None) -> int:
    """Run the node until SIGINT or SIGTERM, then shut down in order: stop taking plans, cancel
    the running one, keep spinning until its callback has answered (and action clients got their
    result), join the executor's threads, destroy the action server and the node, shut the
    context. A signal at any point, start-up included, exits with 0."""
    stop = threading.Event()

    def on_signal(signum, frame):             # noqa: ARG001 - signal handler signature
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    inputs.use_middleware_profile(argv=sys.argv if args is None else args,
                                  default_samples=int(PARAMETERS[inputs.READER_SAMPLES_PARAM][0]))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = MultiThreadedExecutor(num_threads=4)
    try:
        if not stop.is_set():
            node = (factory or PlannerNode)()
            executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        if node is not None:
            node.begin_shutdown()
            _spin_while(executor, lambda: node.in_flight() > 0, SHUTDOWN_WAIT_S)
            if node.in_flight() > 0:
                node.get_logger().error(f"a plan callback did not end within {SHUTDOWN_WAIT_S:g} s of the shutdown")
            _spin_while(executor, lambda: True, RESULT_GRACE_S)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=5.0)
        # rclpy 7.1.6's shutdown() does not wait for running callbacks; join its pool ourselves
        # (not if a plan callback is still stuck after SHUTDOWN_WAIT_S: exiting beats hanging)
        pool = getattr(executor, "_executor", None)
        if pool is not None:
            pool.shutdown(wait=node is None or node.in_flight() == 0)
        if node is not None:
            node._close()
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


if __name__ == "__main__":
    sys.exit(main())
