"""The planner as a managed (lifecycle) node, executable ``planner_lifecycle`` (node
``msfi_planner``), as Nav2's planner server is deployed; the plain ``planner`` is unchanged.

- configure: every parameter checked against its row, the record directory made and written to
  (a probe file), the kernels warmed (a two-target plan in a worker process, so that the first
  request does not compile them inside its time limit); then the interfaces exist (subscriptions,
  service, action, result publishers as lifecycle publishers, /diagnostics). Failure: the node
  stays unconfigured and says why.
- activate: plan requests are taken and results published.
- deactivate: a running plan is cancelled and answered (CANCELED, its log finished) before the
  transition ends; requests then get BUSY "the planner is not active (lifecycle)".
- cleanup: the interfaces destroyed, the catalogue and sun vector dropped.
- shutdown (from any state): as deactivate, then cleanup. SIGINT/SIGTERM end the process as for
  the plain node.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from .params import ROWS, check_parameter
from .planner_node import SHUTDOWN_WAIT_S, PlannerBase, main
from .worker import Job, run_job

WARM_S = 300.0                     # the longest kernel warm-up configure waits for


class LifecyclePlannerNode(PlannerBase, LifecycleNode):
    def __init__(self) -> None:
        LifecycleNode.__init__(self, "msfi_planner")
        self._setup()
        self._active = False
        self.configure_s = self.activate_s = float("nan")
        self._ready_timer = self.create_timer(0.0, self._say_ready)

    def _say_ready(self) -> None:
        self._ready_timer.cancel()
        self.destroy_timer(self._ready_timer)
        self.get_logger().info("msfi_planner ready (lifecycle: unconfigured)")

    def _publisher(self, msg_type, name, qos):
        return self.create_lifecycle_publisher(msg_type, name, qos)

    # ---- transitions ----------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        t0 = time.monotonic()
        why = self._check_all() or self._check_record_directory() or self._warm_kernels()
        if why:
            self.get_logger().error(f"configure failed: {why}")
            return TransitionCallbackReturn.FAILURE
        self._open()
        self.configure_s = time.monotonic() - t0
        self._note(state="inactive")
        self.get_logger().info(f"configured in {self.configure_s:.1f} s (kernels warm)")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        t0 = time.monotonic()
        out = super().on_activate(state)              # the lifecycle publishers
        self._halt.clear()
        self._active = True
        self._note(state="idle")
        self.activate_s = time.monotonic() - t0
        self.get_logger().info(f"active in {self.activate_s * 1000:.1f} ms")
        return out

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._stop_plans("deactivate")
        self._note(state="inactive")
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._close()
        with self._data_lock:
            self.catalogue.clear()
            self._epochs.clear()
            self.sun_vector = None
        self._note(state="unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._stop_plans("shutdown")
        self._close()
        return TransitionCallbackReturn.SUCCESS

    # ---- helpers -----------------------------------------------------------------------------
    def _stop_plans(self, why: str) -> None:
        """No new plans; the running one cancelled and answered before the transition returns."""
        self._active = False
        self._halt.set()
        if not self.wait_idle(SHUTDOWN_WAIT_S):
            self.get_logger().error(f"{why}: a plan callback did not end within {SHUTDOWN_WAIT_S:g} s")
        time.sleep(0.2)                               # its response leaves the executor
        self._halt.clear()

    def _check_all(self) -> str | None:
        for name in ROWS:
            why = check_parameter(name, self.get_parameter(name).value)
            if why:
                return f"parameter {why}"
        return None

    def _check_record_directory(self) -> str | None:
        folder = Path(os.path.expanduser(self.get_parameter("record_directory").value))
        probe = folder / f".msfi-probe-{os.getpid()}"
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe.write_bytes(b"probe")
            probe.unlink()
        except OSError as exc:
            return f"record_directory {folder} is not writable ({exc.strerror or exc})"
        return None

    def _warm_kernels(self) -> str | None:
        """A two-target plan of the demo catalogue in a worker process (the node's own path)."""
        import json

        from msfi_core.model.scenario import DATA
        sc = json.loads((DATA / "tle_demo.json").read_text())
        sc["targets"] = sc["targets"][:2]
        sc.setdefault("optimizer", {}).update(population=20, generations=2, seed=1, time_limit_s=None)
        progress, result, cancel = self._ctx.Queue(), self._ctx.Queue(), self._ctx.Event()
        proc = self._ctx.Process(target=run_job, args=(Job(scenario=sc), progress, cancel, result))
        proc.start()
        try:
            outcome = result.get(timeout=WARM_S)
        except Exception:                             # noqa: BLE001 - queue.Empty, or the process died
            outcome = None
        finally:
            while True:                               # progress records left: the process exits
                try:
                    progress.get_nowait()
                except Exception:                     # noqa: BLE001 - queue.Empty
                    break
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        if outcome is None or outcome.error:
            return f"the kernel warm-up failed ({outcome.message if outcome else 'no answer'})"
        return None


def main_lifecycle(args: list[str] | None = None) -> int:
    return main(args, factory=LifecyclePlannerNode)


if __name__ == "__main__":
    sys.exit(main_lifecycle())
