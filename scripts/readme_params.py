"""Rewrite the README's parameter table from ros2_circlat.node_params (the test holds it verbatim)."""
import re
from pathlib import Path

from ros2_circlat.node_params import markdown_table

readme = Path(__file__).resolve().parents[1] / "README.md"
text = readme.read_text()
new = re.sub(r"^\| parameter \| type \|.*?\n(?!\|)", lambda m: markdown_table(), text, count=1, flags=re.S | re.M)
readme.write_text(new)
print("README parameter table:", "unchanged" if new == text else "rewritten")
