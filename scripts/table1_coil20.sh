#!/usr/bin/env bash
# Table 1 (COIL-proc, 4 folds by object) on COIL-20: the paper's model (no BatchNorm), the paper's
# architecture + BatchNorm, and ours, 1.5 min each per fold on a CPU.
# Usage: scripts/table1_coil20.sh COIL20_DIR   (about 20 minutes on 2 cores)
set -euo pipefail
src=${1:?usage: $0 COIL20_DIR}
[ -d runs/coil20-proc ] || circlat data coil-proc "$src" runs/coil20-proc
for k in 0 1 2 3; do
  circlat train --config train_configs/coil20_proc.yaml --set fold=$k --set label="Iter $((k+1))" --out runs/coil20/ours_fold$k.pt --quiet
  circlat train --config train_configs/coil20_proc_paper.yaml --set fold=$k --set label="Iter $((k+1))" --out runs/coil20/paper_fold$k.pt --quiet
  circlat train --config train_configs/coil20_proc_paper.yaml --set model.batchnorm=true --set fold=$k \
    --set label="Iter $((k+1))" --out runs/coil20/paperbn_fold$k.pt --quiet
done
for m in ours paper paperbn; do  # ours | the paper's model | paper architecture + BatchNorm
  echo "## $m"
  circlat evaluate --data runs/coil20-proc --json runs/coil20/$m.json \
    --checkpoint runs/coil20/${m}_fold0.pt --checkpoint runs/coil20/${m}_fold1.pt \
    --checkpoint runs/coil20/${m}_fold2.pt --checkpoint runs/coil20/${m}_fold3.pt
done
