#!/usr/bin/env bash
# Rebuild models/circlat_tabletop.pt (about 40 minutes on 2 CPU cores): the default model's mask head on
# rendered table-top scenes, then its polar stack on that head's masks (train_configs/circlat_tabletop/).
# Usage: scripts/rebuild_tabletop.sh COIL20_DIR
set -euo pipefail
COIL=${1:?usage: scripts/rebuild_tabletop.sh COIL20_DIR}
T=train_configs/circlat_tabletop
[ -d runs/apc80/N5 ] || { circlat data synth-scans runs/scans80 --objects 80 --cameras 5 --poses 120 --seed 0 \
  && circlat data apc-proc runs/scans80 runs/apc80 --camera N5 --n-test 20; }                 # 3 min
circlat data scenes runs/scenes_train8k --scenes 8000 --seed 100 --split train \
  --families procedural,structured,photo                                                       # 3 min
circlat train --config $T/01_mask_rendered_scenes.yaml --set coil.src="$COIL"                  # the head
circlat train --config $T/02_polar_rendered_scenes.yaml --set coil.src="$COIL"                 # the polar stack
circlat export --checkpoint runs/tabletop_b/model.pt --out models/circlat_tabletop.pt
