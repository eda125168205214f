#!/usr/bin/env bash
# Rebuild the default model, models/circlat_robust.pt, from nothing (about 6 hours on 2 CPU cores):
# synthetic N5 scans, then the twelve training steps of train_configs/circlat_robust/ in order (each starts
# from the previous one's weights), then the export. Usage: scripts/rebuild_default.sh COIL20_DIR
set -euo pipefail
COIL=${1:?usage: scripts/rebuild_default.sh COIL20_DIR}
R=train_configs/circlat_robust
circlat data synth-scans runs/scans80 --objects 80 --cameras 5 --poses 120 --seed 0          # 2 min
circlat data apc-proc runs/scans80 runs/apc80 --camera N5 --n-test 20                        # 1 min
circlat train --config $R/01_robust_n5.yaml                                                   # encoder and decoder, eq. 6
circlat train --config $R/02_robust_n5_stage2.yaml --set coil.src="$COIL"                     # + COIL-20 objects 1-10
circlat train --config $R/03_robust_n5_mask.yaml --set coil.src="$COIL"                       # the mask head
circlat train --config $R/04_robust_n5_polar.yaml --set coil.src="$COIL"                      # the polar stack on its masks
circlat train --config $R/05_robust_n5_mask_scenes.yaml --set coil.src="$COIL"                # the head on cluttered scenes
circlat train --config $R/06_robust_n5_polar_scenes.yaml --set coil.src="$COIL"
circlat export --checkpoint runs/robust_n5_polar_scenes/model.pt --out runs/robust_stage5.pt
circlat train --config $R/07_robust_n5_mask_stage6.yaml --set coil.src="$COIL"                # the head, longer
circlat train --config $R/08_robust_n5_polar_stage6.yaml --set coil.src="$COIL"
circlat export --checkpoint runs/stage6b/model.pt --out runs/stage6.pt
circlat train --config $R/09_robust_n5_mask_stage7.yaml --set coil.src="$COIL"                # the head, longer
circlat train --config $R/10_robust_n5_polar_stage7.yaml --set coil.src="$COIL"
circlat export --checkpoint runs/stage7b/model.pt --out runs/stage7.pt
circlat train --config $R/11_robust_n5_mask_stage8.yaml --set coil.src="$COIL"                # the head, recoloured bank
circlat train --config $R/12_robust_n5_polar_stage8.yaml --set coil.src="$COIL"
circlat export --checkpoint runs/stage8b/model.pt --out models/circlat_robust.pt
