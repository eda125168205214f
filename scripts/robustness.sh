#!/usr/bin/env bash
# Reproduce the default model and docs/robustness (about 6 hours on 2 CPU cores).
# Usage: scripts/robustness.sh COIL20_DIR
set -euo pipefail
COIL=${1:?usage: scripts/robustness.sh COIL20_DIR}
circlat data synth-scans runs/scans80 --objects 80 --cameras 5 --poses 120 --seed 0          # 2 min
circlat data apc-proc runs/scans80 runs/apc80 --camera N5 --n-test 20                        # 1 min
circlat train --config configs/robust_n5.yaml                                                 # stage 1
circlat train --config configs/robust_n5_stage2.yaml --set coil.src="$COIL"                   # stage 2
circlat train --config configs/robust_n5_mask.yaml --set coil.src="$COIL"                     # stage 3: mask head
circlat train --config configs/robust_n5_polar.yaml --set coil.src="$COIL"                    # stage 4: polar stack
circlat train --config configs/robust_n5_mask_scenes.yaml --set coil.src="$COIL"              # stage 5a: head, cluttered scenes
circlat train --config configs/robust_n5_polar_scenes.yaml --set coil.src="$COIL"             # stage 5b: polar stack
circlat export --checkpoint runs/robust_n5_polar_scenes/model.pt --out runs/robust_stage5.pt
circlat train --config configs/robust_n5_mask_stage6.yaml --set coil.src="$COIL"              # stage 6a: head, longer
circlat train --config configs/robust_n5_polar_stage6.yaml --set coil.src="$COIL"             # stage 6b: polar stack
circlat export --checkpoint runs/stage6b/model.pt --out runs/stage6.pt
circlat train --config configs/robust_n5_mask_stage7.yaml --set coil.src="$COIL"              # stage 7a: head, longer
circlat train --config configs/robust_n5_polar_stage7.yaml --set coil.src="$COIL"             # stage 7b: polar stack
circlat export --checkpoint runs/stage7b/model.pt --out runs/stage7.pt
circlat train --config configs/robust_n5_mask_stage8.yaml --set coil.src="$COIL"              # stage 8a: head, recoloured bank
circlat train --config configs/robust_n5_polar_stage8.yaml --set coil.src="$COIL"             # stage 8b: polar stack
circlat export --checkpoint runs/stage8b/model.pt --out models/circlat_robust.pt
python3 scripts/teacher_probe.py models/circlat_robust.pt "$COIL" --poseset runs/apc80/N5        # where the error lies
circlat train --config configs/synth_n5_paper.yaml                                            # paper preset
circlat bench robustness --coil "$COIL" --coil-objects 11-20 --poseset runs/apc80/N5 \
    --model default=models/circlat_robust.pt --model "overhead polar (old default)"=models/circlat_n5.pt \
    --model "paper preset"=runs/paper_n5/model.pt --pairs 200 --out docs/robustness
# Headline rows repeated with three more seeds; the card quotes their medians.
for s in 1 2 3; do
  circlat bench robustness --coil "$COIL" --coil-objects 11-20 --poseset runs/apc80/N5 \
      --model default=models/circlat_robust.pt --model old=models/circlat_n5.pt \
      --pairs 200 --families robot,offset --seed $s --out runs/rb_seed$s --quiet > /dev/null
done
python3 scripts/seed_medians.py runs/rb_seed1 runs/rb_seed2 runs/rb_seed3
