#!/usr/bin/env bash
# Design observer gains for a model file from the command line (no scenario, no MuJoCo):
#   testbed synth --model examples/pendulum_model.toml [--method decay] [--beta 0.9]
# It prints the synthesis as JSON (gains q x n1 x p with rows gain_rows and columns
# gain_columns, the achieved decay, and the per-rule Assumption 1 checks under
# "assumptions") and exits 0 if the LMI is feasible, 1 if not, 2 on a bad file.
# Here the JSON is summarised in a few lines; set PYTHON to choose the interpreter.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
python=${PYTHON:-python3}

"$python" -m testbed synth --model "$here/pendulum_model.toml" --beta 0.9 \
    | "$python" -c '
import json, sys
d = json.load(sys.stdin)
print("feasible:", d["feasible"], "| achieved decay:", round(d["achieved_decay"], 4))
print("assumptions hold:", d["assumptions"]["ok"])
print("gains: %d rules x rows %s x columns %s" % (len(d["gains"]), d["gain_rows"], d["gain_columns"]))
sys.exit(0 if d["feasible"] and d["assumptions"]["ok"] else 1)
'
