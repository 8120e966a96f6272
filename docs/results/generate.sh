#!/bin/sh
# Regenerate docs/results: figures (PNG), claims and metrics tables (Markdown), the printed summaries (TXT) and the
# robustness map's JSON, in their full forms; claims.md is all the tables in one file. docs/results.md links to
# these files and copies none of them. Run from the repository root: sh docs/results/generate.sh (the 10 000-run
# sweep takes about 30 s, the robustness map, 42 cells x 2 laws x 2000 runs, about 2 minutes on 2 cores).
# Exit status: the number of experiments whose claims did not all pass (0: every claim passed).
set -u
out=docs/results
failed=0
exp() {
    python3 -m tiltlink.app.cli experiment "$@"
    code=$?
    echo "exit $code : tiltlink experiment $*" >&2
    [ "$code" -eq 0 ] || failed=$((failed + 1))
}
exp reorient --plot $out/reorient.png --markdown $out/reorient.md --record logs/experiments > $out/reorient.txt
exp recovery --plot $out/recovery.png --markdown $out/recovery.md --record logs/experiments > $out/recovery.txt
exp recovery --through mavlink --markdown $out/recovery-mavlink.md --no-record > $out/recovery-mavlink.txt
exp flip --plot $out/flip.png --markdown $out/flip.md --record logs/experiments > $out/flip.txt
exp flip --realistic --plot $out/flip-realistic.png --markdown $out/flip-realistic.md --no-record > $out/flip-realistic.txt
exp flip --through mavlink --markdown $out/flip-mavlink.md --no-record > $out/flip-mavlink.txt
exp sweep --plot $out/sweep.png --markdown $out/sweep.md > $out/sweep.txt
exp sweep --vary inertia=0.7:1.3:7 --vary rotor_lag=0:0.05:6 --cases proposed_sat,conventional_sat -n 2000 \
    --plot $out/sweep-map.png --markdown $out/sweep-map.md --json > $out/sweep-map.json
python3 -m tiltlink.experiments.step_hold --config sih_quadx > $out/step-hold.md || failed=$((failed + 1))
python3 -m tiltlink.experiments.step_hold --config hummingbird >> $out/step-hold.md || failed=$((failed + 1))
cat $out/reorient.md $out/recovery.md $out/recovery-mavlink.md $out/flip.md $out/flip-realistic.md \
    $out/flip-mavlink.md $out/sweep.md $out/sweep-map.md $out/step-hold.md > $out/claims.md
exit $failed
