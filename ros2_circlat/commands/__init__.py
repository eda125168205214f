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

"""The command groups of ``circlat`` (as ros2cli's verbs): one module each, each with a
``register(sub)`` adding its subparser; ``ros2_circlat.cli`` is only the entry point."""

from . import bag, bench, data, demo, estimate, export, library, node, train

GROUPS = (node, estimate, train, data, bag, library, demo, bench, export)
"""In the order ``circlat --help`` lists them."""
