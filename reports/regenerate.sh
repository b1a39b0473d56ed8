#!/usr/bin/env bash
# Regenerate the example comparison reports, one per problem kind:
#   reports/temporal/   ScheduleNet small presets, 2 and 5 robots (RoboGNN Fig. 4/5 layout)
#   reports/coalition/  DBGM scenarios 6r-18t, 6r-100t, 10r-100t (Table I layout)
#   reports/transport/  tiny blocking cells and the IFAC random cell
# Small on purpose (a few minutes on 2 cores). Resumable: a re-run only computes missing
# or failed rows; pass --fresh to recompute everything. Extra arguments go to every command.
# Usage: reports/regenerate.sh [--fresh] [--jobs N]
set -euo pipefail
cd "$(dirname "$0")/.."
RS=robosched
if [ -x .venv/bin/robosched ]; then RS=.venv/bin/robosched; fi

"$RS" report --instances temporal:small-r2:4 temporal:small-r5:4 \
  --methods cpsat,milp,edf,tercio,priority,gnn,gnn+cpsat --time-limit 5 --jobs 2 --seed 0 \
  --title "robosched example report: temporal (ScheduleNet small, 2 and 5 robots)" \
  --out reports/temporal "$@"

"$RS" report --instances coalition:6r-18t:4 coalition:6r-100t:2 coalition:10r-100t:2 \
  --methods cpsat,milp,rand,grp,priority --time-limit 5 --jobs 2 --seed 0 \
  --title "robosched example report: coalition (DBGM scenarios)" \
  --out reports/coalition "$@"

"$RS" report --instances transport:tiny:3 transport:ifac-random:3 \
  --methods cpsat,milp,fifo,priority --time-limit 5 --jobs 2 --seed 0 \
  --title "robosched example report: transport (tiny cells, IFAC random cell)" \
  --out reports/transport "$@"
