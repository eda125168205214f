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
