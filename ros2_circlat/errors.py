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

"""The project's one user-facing error class.

Errors a user can cause (bad path, wrong file naming, unsupported encoding, mismatched
checkpoint) raise :class:`CirclatError` with a sentence that names the offending thing and the
fix; the CLI prints it in one line and exits non-zero.
"""

from __future__ import annotations


class CirclatError(Exception):
    """A problem the user can fix: the message names the file or value and what is wrong."""


def startup_error(e: BaseException) -> str:
    """One line for a start-up failure: which parameter or argument, and what is allowed."""
    import re

    try:
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException, ParameterException
    except ImportError:  # a ROS-free caller: no rclpy exception to name
        InvalidParameterTypeException = InvalidParameterValueException = ParameterException = ()  # type: ignore

    from .params import BY_NAME

    text = str(e).replace("\n", " ")
    if isinstance(e, CirclatError):
        return text
    if isinstance(e, ParameterException):
        name = text.rsplit(": ", 1)[-1].strip()
        prm = BY_NAME.get(name)
        allowed = ""
        if prm:
            allowed = f"; {name} takes {'an' if prm.type_name == 'int' else 'a'} {prm.type_name}"
            allowed += f" in {prm.allowed()}" if prm.allowed() else ""
        if isinstance(e, InvalidParameterTypeException):
            m = re.search(r"to '(.*)' of type '(\w+)'", text)
            got = f"{m.group(1)} ({m.group(2).lower()})" if m else "?"
            return (
                f"parameter {name}={got}: wrong type{allowed}"
                + (
                    f" (write {m.group(1)}.0 for a float)"
                    if m and prm and prm.type_name == "float" and m.group(2) == "INTEGER"
                    else ""
                )
                + "."
            )
        if isinstance(e, InvalidParameterValueException):
            m = re.search(r"value \((.*?)\) for parameter", text)
            return f"parameter {name}={m.group(1) if m else '?'}: out of range{allowed}."
        return f"parameter {name}: {text}"
    if type(e).__name__ == "UnknownROSArgsError":
        return f"unknown ROS arguments {text}; see circlat_node --help."
    if type(e).__name__ == "RCLError":
        text = re.sub(r",? at /\S+:\d+", "", text).replace("failed to initialize rcl: ", "")
        text = text.replace(". Error: error not set", "")
        if "parameter override rule" in text and text.rstrip("'. ").endswith(":="):
            text += " (an empty string is written NAME:='')"
        return f"ROS arguments: {text.strip()}"
    if "QoS override" in text:
        return (
            f"{text} (qos_overrides.<topic>.subscription.reliability: reliable | best_effort; "
            "history: keep_last | keep_all; depth: an integer)"
        )
    return f"{type(e).__name__}: {text}"
