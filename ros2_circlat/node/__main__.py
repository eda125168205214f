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


"""``python -m ros2_circlat.node``: the node as a program, as ``circlat_node``."""

import signal
import sys

signal.signal(signal.SIGINT, lambda *_: sys.exit(0))  # Ctrl-C while the imports below still run exits quietly

from .main import entry  # noqa: E402  (after the guard: the imports are slow)

sys.exit(entry())
