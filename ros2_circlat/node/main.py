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

"""``circlat_node`` as a program: the command line, start-up errors in one line, signals and a clean exit.

The node class (:class:`.node.CirclatNode`) is wiring; this module is the process around it: parse the
arguments (``--help`` without ROS), ``rclpy.init`` with rcl's own noise held back, build the node, spin,
and leave the DDS graph however the process is stopped (SIGINT, SIGTERM, SIGHUP, a start-up mistake), without a
traceback and with the right exit code.
"""

from __future__ import annotations

import os
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException

from ..errors import startup_error
from ..params import help_text


def _init_quietly(argv) -> None:
    """rclpy.init, holding back rcl's own "Failed to parse global arguments" log line: on failure the
    one-line error says it better; on success whatever rcl wrote is passed on to stderr."""
    import os
    import tempfile

    with tempfile.TemporaryFile() as held:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(held.fileno(), 2)
        try:
            rclpy.init(args=argv)
        except BaseException:
            os.dup2(saved, 2)
            raise
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        held.seek(0)
        sys.stderr.write(held.read().decode(errors="replace"))


_stopped_by_signal = False  # main() returned because of SIGINT/SIGTERM (see the __main__ block)


def _leave_graph(timeout: float | None = None) -> None:
    """Shut the rclpy context down now (leave the DDS graph), unless a signal already did.

    rclpy's signal handler shuts the context down from its own thread, so ``ok()`` can still read True
    an instant before ``shutdown()`` finds it done (RCLError "rcl_shutdown already called").
    ``timeout``: wait at most that long for it, errors ignored (after a start-up error, whose line is
    printed already, the process must still end).
    """
    if timeout is None:
        _shutdown_context(quiet=False)
        return
    import threading

    t = threading.Thread(target=_shutdown_context, args=(True,), daemon=True)
    t.start()
    t.join(timeout)


def _shutdown_context(quiet: bool) -> None:
    try:
        if rclpy.ok():
            rclpy.shutdown()
    except Exception:
        if rclpy.ok() and not quiet:
            raise


def _stopped() -> None:
    global _stopped_by_signal
    _stopped_by_signal = True


_failed_at_start_up = False  # main() returned 2 for a start-up mistake (see finish)


def _end_without_finalisation() -> None:
    global _failed_at_start_up
    _failed_at_start_up = True


def finish(rc: int) -> int:
    """After :func:`main`: when a signal stopped the node, end the process here (everything is shut
    down; stdout/stderr are flushed), skipping the interpreter's and the extensions' finalisation,
    where a SIGINT that rclpy's handler still holds could end the process as killed by SIGINT (rc -2)
    although main returned 0; likewise after a start-up mistake (its
    error line printed, the context shut down), where nothing is left to finalise but a half-built
    node's DDS entities. Otherwise return ``rc``."""
    if _stopped_by_signal or _failed_at_start_up:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    return rc


_rclpy_handles_signals = False  # set once rclpy.init has installed its signal handlers (see main)


def _sigint(signum, frame) -> None:
    """The program's Python-level SIGINT handler (:func:`entry` and ``python -m``): before rclpy.init,
    the usual KeyboardInterrupt; after it, nothing, since rclpy's own handler (which calls this one
    after it) shuts the context down and the node winds down from that. A KeyboardInterrupt raised
    there could surface inside Python code that C++ called (torch's checkpoint loading, rclpy's
    callbacks), where pybind11 cannot pass it on and aborts the process (rc -6, "terminate called
    after throwing an instance of 'pybind11::error_already_set'")."""
    if not _rclpy_handles_signals:
        raise KeyboardInterrupt


def entry() -> int:
    """The ``circlat_node`` console script."""
    import signal

    signal.signal(signal.SIGINT, _sigint)
    _hang_up_as_interrupt()
    return finish(main())


def _hang_up_as_interrupt() -> None:
    """SIGHUP (the terminal closed, a supervisor's reload) ends the node as SIGINT does, cleanly,
    instead of killing it where it stands. A Python-level handler replaces the default action in
    every thread; the interpreter writes each handled signal's number to its wakeup pipe, and a
    waiter thread turns a SIGHUP there into SIGINT at once (the main thread may be blocked in rcl's
    wait, where a Python handler would only run at its next callback), so the one well-trodden
    shutdown path runs, before rclpy's handlers exist or after."""
    import signal
    import threading

    r, w = os.pipe()
    os.set_blocking(w, False)
    signal.signal(signal.SIGHUP, lambda signum, frame: None)
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)

    def wait() -> None:
        while True:
            got = os.read(r, 64)
            if not got:
                return
            if signal.SIGHUP in got:
                os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=wait, name="circlat-sighup", daemon=True).start()


def main(args=None) -> int:
    global _rclpy_handles_signals
    argv = list(sys.argv if args is None else args)
    user = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user or "--help" in user:
        sys.stdout.write(help_text())
        return 0
    if user:
        print(
            f"circlat_node: error: unknown arguments {' '.join(user)!r}; node options go after --ros-args "
            f"(e.g. --ros-args -p mode:=reference); see circlat_node --help.",
            file=sys.stderr,
        )
        return 2
    node = None
    initialised = False
    try:
        try:
            _init_quietly(argv)
            initialised = True
            _rclpy_handles_signals = True
            from . import lifecycle as node_module

            node = node_module.CirclatNode()
        except Exception as e:  # a start-up mistake is one line naming it, never a traceback
            if initialised and not rclpy.ok():
                _stopped()
                return 0  # SIGINT/SIGTERM during start-up: rclpy shut the context down under the constructor
            print(f"circlat_node: error: {startup_error(e)}", file=sys.stderr)
            _leave_graph(timeout=5.0)
            _end_without_finalisation()
            return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        # also when the KeyboardInterrupt of a SIGINT whose context shutdown made the constructor
        # fail (RCLError "context is invalid") is raised inside the handler above, as it can be at
        # its first line (a traceback and rc -2 otherwise)
        _stopped()
        _leave_graph()  # leave the DDS graph now, not when the participant's lease expires
        return 0
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        _stopped()
    except Exception:
        # SIGINT/SIGTERM: rclpy's handler shut the context down while the executor was building its
        # wait set (RCLError "context is not valid") or taking a message (RuntimeError "Unable to
        # convert call argument", the context still marked ok an instant before the shutdown lands):
        # an ordinary shutdown, not an error. Wait a moment for it.
        deadline = time.monotonic() + 1.0
        while rclpy.ok() and time.monotonic() < deadline:
            time.sleep(0.01)
        if rclpy.ok():
            raise
        _stopped()
    finally:
        node.destroy_node()  # stops the inference worker before the context goes
        _leave_graph()
    return 0
