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

"""Write docs/parameters.md from ros2_circlat.node_params (test_package holds it verbatim)."""

from pathlib import Path

from ros2_circlat.node_params import markdown_table

HEAD = """# Node parameters

`circlat_node --help` prints the same table and exits without starting anything. Every parameter is in
`config/circlat_node.yaml` with its default (installed to `share/ros2_circlat/config`); this page, the
help text and the node's declarations come from one table, `ros2_circlat/node_params.py` (regenerate
this page with `python3 scripts/params_doc.py`). Runtime parameters change with `ros2 param set` and take
effect at once; the others are read at configure: `ros2 param set` takes them only while the node is
unconfigured (with `autostart:=false`, or after `deactivate` and `cleanup`), then `configure` reads them.

"""

out = Path(__file__).resolve().parents[1] / "docs" / "parameters.md"
text = HEAD + markdown_table()
old = out.read_text() if out.is_file() else ""
out.write_text(text)
print("docs/parameters.md:", "unchanged" if text == old else "rewritten")
