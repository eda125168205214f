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

"""``circlat``: the entry point. One subcommand per job, one module per command group in
:mod:`.commands` (train/evaluate, node, data, bag, library, demo, bench, export).

Errors the user can fix print one line (``circlat: error: ...``) and exit 2, never a traceback;
``circlat node ...`` hands everything after ``node`` to rclpy.
"""

from __future__ import annotations

import argparse
import sys

from .errors import CirclatError


def build_parser() -> argparse.ArgumentParser:
    from .commands import GROUPS

    p = argparse.ArgumentParser(prog="circlat", description="Rotation estimation with circular latent spaces.")
    sub = p.add_subparsers(dest="cmd", required=True)
    for group in GROUPS:
        group.register(sub)
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["node"]:  # everything after `node` belongs to rclpy (--ros-args -p ..., --params-file)
        rest = argv[1 : argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
        if "-h" in rest or "--help" in rest:  # help without rclpy, torch or the model
            from .params import help_text

            sys.stdout.write(help_text())
            return 0
        from .node import main as node_main

        return node_main.finish(node_main.main(["circlat_node"] + argv[1:]))
    args = build_parser().parse_args(argv)
    try:
        rc = args.func(args)
    except CirclatError as e:
        print(f"circlat: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # permissions, full disk, ...: the message names the file
        print(f"circlat: error: {e.strerror or e} ({e.filename or 'no file name'})", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("circlat: interrupted", file=sys.stderr)
        return 130
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
