# Copyright 2026 ros2_circlat maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""The ROS 2 perception node: paired images in, yaw and grasp angle out.

The node class is wiring: :mod:`.declare` declares and checks its parameters, :mod:`.inputs`
decodes, crops and pairs what the subscriptions hand over, one worker thread
(:class:`~.worker.LatestOnlyWorker`) runs :class:`~.jobs.Pipeline` (:class:`~ros2_circlat.pipeline.PairPipeline`:
the encoder, eq. 7, the peer check) on the newest pair, :class:`~.outputs.Outputs` publishes, and
:mod:`.diagnostics` reports. See README "Interfaces". The process around the node (arguments,
start-up errors, signals) is :mod:`.main`.
"""

from __future__ import annotations

import threading

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.service import Service
from std_srvs.srv import Trigger

from ..errors import CirclatError, startup_error
from ..params import RUNTIME
from ..pipeline import AccuracyPolicy
from . import declare
from .diagnostics import status_array, twin_warning
from .inputs import Inputs, subscribe
from .jobs import Pipeline
from .outputs import Outputs
from .shm import low_space_warning
from .stats import NodeStats
from .worker import LatestOnlyWorker


class CirclatNode(LifecycleNode):
    """The rotation estimator as a managed (lifecycle) node; with ``autostart`` it configures and
    activates itself, so ``ros2 run`` alone works.

    configure: read and check the parameters, load the model (and library); activate: the
    subscriptions, publishers, service and the inference worker; deactivate: all of those go (nothing
    is received, nothing published); cleanup: the model goes; shutdown: from any state.
    ``/diagnostics`` is published in every state.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__("circlat_node", **kwargs)
        self._names = declare.declare(self)
        self.p = {n: self.get_parameter(n).value for n in self._names}
        moved = declare.moved_parameter(self._parameter_overrides)
        if moved:
            raise CirclatError(moved)
        for line in declare.unknown_parameters(self._parameter_overrides, self._names):
            self.get_logger().warning(line)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.lock = threading.Lock()  # pairing and the node's state (callbacks vs. worker)
        self.stats = NodeStats()
        self.policy = AccuracyPolicy("fast")
        self.pipeline: Pipeline | None = None  # configured: the models
        self.inputs: Inputs | None = None  # configured: pairing
        self.worker: LatestOnlyWorker | None = None  # active
        self.out: Outputs | None = None  # active
        self.subs: list = []  # active
        self.srv: Service | None = None  # ~/capture_reference, while active
        self.lifecycle = "unconfigured"  # the lifecycle state, as /diagnostics reports it
        self._failure = ""  # the last failed transition, one line ("" after a success)
        self._transition_error: BaseException | None = None
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.diag_timer = self.create_timer(self.p["diagnostics_period"], self._guarded(self._publish_diagnostics))
        if self.p["autostart"]:
            for trigger in (self.trigger_configure, self.trigger_activate):
                trigger()
                if self._transition_error is not None:
                    raise self._transition_error  # main() prints it as one line

    # ------------------------------------------------------------------ lifecycle
    def _failed(self, what: str, e: BaseException) -> TransitionCallbackReturn:
        """A transition that failed: with autostart the constructor raises it (one line from main);
        a managed node logs it and stays where it was, as lifecycle nodes do."""
        self._transition_error = e
        self._failure = f"{what} failed: {startup_error(e)}"
        if not self.p.get("autostart", True):
            self.get_logger().error(self._failure)
        return TransitionCallbackReturn.FAILURE

    def on_configure(self, state) -> TransitionCallbackReturn:
        try:
            p = declare.resolve({n: self.get_parameter(n).value for n in self._names}, self.get_logger())
            self.p = p
            self.stats = NodeStats()
            self.pipeline = Pipeline(p, self.stats, self.lock, self.get_logger())
            self.policy = self.pipeline.policy
            head = self.pipeline.pairs.head() if p["crop"] == "grabcut" else None
            self.inputs = Inputs(p, self.stats, self.lock, self.get_logger(), self._submit, head)
        except Exception as e:
            self._drop_model()
            return self._failed("configure", e)
        for line in (low_space_warning(), self.pipeline.pairs.calibration_warning()):
            if line:
                self.get_logger().warning(line)
        self.lifecycle, self._failure = "inactive", ""
        self.destroy_timer(self.diag_timer)  # diagnostics_period is a start-up parameter, read at configure
        self.diag_timer = self.create_timer(p["diagnostics_period"], self._guarded(self._publish_diagnostics))
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state) -> TransitionCallbackReturn:
        assert self.inputs is not None and self.pipeline is not None  # configured (rclpy's state machine)
        try:
            p = self.p
            self.out = Outputs(self)  # publishers first: a message may arrive as soon as a subscription exists
            self.worker = LatestOnlyWorker(
                self._process_job, self._worker_error, capacity=p["max_pending"], spin_s=p["spin_wait_ms"] / 1e3
            )
            self.worker.start()
            self.subs = subscribe(self, p, self.inputs, self._guarded)
            self.srv = self.create_service(Trigger, "~/capture_reference", self._on_capture)
        except Exception as e:  # e.g. a bad qos_overrides value, raised by create_subscription
            self._deactivate()
            return self._failed("activate", e)
        self.lifecycle, self._failure = "active", ""
        self.get_logger().info(f"active: {self.pipeline.describe()}")
        return super().on_activate(state)

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        self.lifecycle = "inactive"
        return super().on_deactivate(state)

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        self._drop_model()
        self.lifecycle = "unconfigured"
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        self._deactivate()
        self._drop_model()
        self.lifecycle = "finalized"
        return TransitionCallbackReturn.SUCCESS

    def _drop_model(self) -> None:
        if self.pipeline is not None:
            self.pipeline.close()
        self.pipeline = self.inputs = None

    def _deactivate(self) -> None:
        """Subscriptions and service go first (nothing new arrives), then the worker, then the
        publishers (the worker may be publishing its last estimate)."""
        for sub in self.subs:
            self.destroy_subscription(sub)
        self.subs = []
        if self.srv is not None:
            self.destroy_service(self.srv)
            self.srv = None
        self._stop_worker()
        if self.out is not None:
            self.out.destroy()
            self.out = None

    def _stop_worker(self) -> None:
        if self.worker is not None:
            self.worker.stop()
        self.worker = None

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        """Parameter changes. rclpy has already refused other types and values outside the declared
        ranges (:func:`.declare.descriptor`); what is left needs the node: a start-up parameter
        only while unconfigured (configure reads it), an object_id must be in the library."""
        library = self.pipeline.library if self.pipeline is not None else None
        for prm in params:
            v = prm.value
            if prm.name in self._names and prm.name not in RUNTIME and self.lifecycle != "unconfigured":
                return SetParametersResult(
                    successful=False,
                    reason=f"{prm.name} is a start-up parameter, read at configure: set it while the node is "
                    f"unconfigured (it is {self.lifecycle}: deactivate and clean it up first).",
                )
            if prm.name == "object_id" and library is not None and v and v not in library.names:
                return SetParametersResult(successful=False, reason=f"object_id {v!r} is not in the library.")
        with self.lock:
            for prm in params:
                if prm.name not in RUNTIME:
                    continue
                self.p[prm.name] = prm.value  # configure reads the values while unconfigured
                if prm.name == "slop" and self.inputs is not None:
                    self.inputs.set_slop(prm.value)
                if prm.name == "ambiguity_margin" and self.pipeline is not None:
                    self.pipeline.set_ambiguity_margin(prm.value)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ callbacks and the worker
    def _guarded(self, callback):
        """A subscription callback that no exception escapes: whatever one message does is counted."""

        def run(*args):
            try:
                callback(*args)
            except Exception as e:
                if not self.context.ok():
                    return  # shutting down: a signal took the context while this message was published
                self.stats.count("callback_errors", f"{type(e).__name__}: {str(e)[:200]}")
                self.get_logger().error(
                    f"a message could not be handled: {type(e).__name__}: {e}", throttle_duration_sec=5.0
                )

        return run

    def _submit(self, job) -> None:
        """A complete job (:meth:`Inputs.offer`, under the lock) to the worker; the one it replaces is dropped."""
        self.policy.offered()
        if self.worker is not None and self.worker.submit(job):
            self.stats.count("pairs_dropped")

    def _on_capture(self, request, response):
        if self.p["mode"] != "reference":
            response.success = False
            response.message = f"capture_reference only works in mode reference (mode is {self.p['mode']})."
            return response
        with self.lock:
            self.inputs.capture_next = True
        response.success = True
        response.message = "the next current image becomes the reference"
        return response

    def _process_job(self, job) -> None:
        inputs, pipeline = self.inputs, self.pipeline
        if inputs is not None and pipeline is not None:
            pipeline.process(job, inputs.take_reference(), self.out)

    def _worker_error(self, e: BaseException) -> bool:
        """The worker's handler: count and log, and keep serving (False: shutting down, stop)."""
        if self.worker is None or not self.worker.running or not self.context.ok():
            return False  # shutting down: the context went while a pair was in flight
        self.stats.count("estimator_errors", f"{type(e).__name__}: {str(e)[:200]}")
        self.get_logger().error(f"estimation failed: {type(e).__name__}: {e}", throttle_duration_sec=5.0)
        return True

    # ------------------------------------------------------------------ diagnostics
    def diagnostics(self) -> dict:
        """The key/values /diagnostics publishes (:meth:`NodeStats.snapshot`)."""
        assert self.inputs is not None, "diagnostics of a node that is not configured"
        return {**self.stats.snapshot(self.inputs.pairer), **self.policy.summary()}

    def status(self, c: dict) -> tuple[str, str]:
        needs = ("current",) if self.p["mode"] != "pair" else ("reference", "current")
        return self.stats.status(c, needs, self.p["slop"])

    def _publish_diagnostics(self):
        if self.lifecycle != "active":  # nothing is processed: the state (and a failed transition) alone
            level = "ERROR" if self._failure else "OK"
            message = self.lifecycle + (f"; {self._failure}" if self._failure else ": not processing images")
            values = {"lifecycle_state": self.lifecycle}
        else:
            values = {"lifecycle_state": "active", **self.diagnostics()}
            level, message = self.status(values)
            twins = twin_warning(self) if level == "OK" else None
            if twins:
                level, message = "WARN", twins
        name = self.get_fully_qualified_name()
        values = {"model_path": self.p["model_path"], **values}
        stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(status_array(name, self.stats.frame_id or name, level, message, values, stamp))

    def destroy_node(self) -> None:
        self._stop_worker()  # before the context goes: no publish on a dead context
        return super().destroy_node()
