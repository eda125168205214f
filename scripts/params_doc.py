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

"""Rewrite the README's parameter table from ros2_circlat.node_params (the test holds it verbatim)."""

import re
from pathlib import Path

from ros2_circlat.node_params import markdown_table

readme = Path(__file__).resolve().parents[1] / "README.md"
text = readme.read_text()
new = re.sub(r"^\| parameter \| type \|.*?\n(?!\|)", lambda m: markdown_table(), text, count=1, flags=re.S | re.M)
readme.write_text(new)
print("README parameter table:", "unchanged" if new == text else "rewritten")
