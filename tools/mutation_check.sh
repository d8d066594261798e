#!/usr/bin/env bash
# The mutation check: mutmut (pyproject.toml's [tool.mutmut]: the modules that decide
# behaviour, and the test selection) on a copy of the tree, then the score and the
# surviving mutants.
#
#   tools/mutation_check.sh [WORKDIR]          # every mutant, in WORKDIR (default: a temp dir)
#   SAMPLE=800 tools/mutation_check.sh DIR     # a uniform random sample of the mutants
#   tools/mutation_check.sh --report WORKDIR   # the score and survivors of a run (so far)
#
# The copy keeps the work tree clean (mutmut writes mutants/ beside the sources) and lets
# the run go on while the tree changes. A WORKDIR kept from an earlier run is resumed:
# mutmut re-tests only what changed. It runs at the lowest priority on one core; all
# ~10 000 mutants take many hours, a sample of 800 one to two (it is not part of CI):
# mutmut tests the cheap mutants first, so the score of an unfinished run (it counts the
# mutants checked so far) leans to them. Needs the `mutation` extra
# (pip install -e '.[mutation]'). FROM=DIR copies the package and tests from DIR instead of
# this repository; SEED picks another sample.
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
py="${PYTHON:-$repo/.venv/bin/python}"
report_only=0
if [[ "${1:-}" == "--report" ]]; then
    report_only=1
    shift
    [[ $# -eq 1 ]] || { echo "usage: $0 --report WORKDIR" >&2; exit 2; }
fi
work="${1:-$(mktemp -d -t drake_dcm_mutation.XXXXXX)}"
src="${FROM:-$repo}"

if [[ $report_only -eq 0 ]]; then
    mkdir -p "$work"
    for part in drake_dcm tests tools lcmtypes; do
        rm -rf "${work:?}/$part"
        cp -r "$src/$part" "$work/$part"
    done
    cp "$repo/pyproject.toml" "$work/pyproject.toml"
    find "$work" -name __pycache__ -prune -exec rm -rf {} +
    echo "mutation check in $work (from $src)"
    cd "$work"
    # property tests: the CI examples, a failure not shrunk (only the verdict counts)
    export HYPOTHESIS_PROFILE=mutation
    names=()
    if [[ -n "${SAMPLE:-}" ]]; then
        # the mutants and the tests' coverage first (a run for no mutant: it stops there),
        # then a seeded sample of the mutants
        nice -n 19 "$py" -m mutmut run --max-children 1 "no mutant has this name" \
            >/dev/null 2>&1 || true
        mapfile -t names < <("$py" - "$SAMPLE" "${SEED:-0}" <<'EOF'
import json, pathlib, random, sys
keys = sorted(k for p in pathlib.Path("mutants").rglob("*.py.meta")
              for k in json.loads(p.read_text())["exit_code_by_key"])
n = min(int(sys.argv[1]), len(keys))
print("\n".join(sorted(random.Random(int(sys.argv[2])).sample(keys, n))))
EOF
)
        echo "a sample of ${#names[@]} mutants"
    fi
    nice -n 19 "$py" -m mutmut run --max-children 1 "${names[@]}" || true
fi

cd "$work"
"$py" - <<'EOF'
import collections, json, pathlib, re
from mutmut.stats import status_by_exit_code
status = {}
for p in sorted(pathlib.Path("mutants").rglob("*.py.meta")):
    for k, code in json.loads(p.read_text())["exit_code_by_key"].items():
        status[k] = status_by_exit_code[code]
done = {k: v for k, v in status.items() if v not in ("not checked", "skipped")}
count = collections.Counter(done.values())
# a mutant that makes the tests time out or crash is detected as well as one they fail
killed = count["killed"] + count["timeout"] + count["segfault"]
print(f"mutants: {len(status)}, checked {len(done)}: " +
      ", ".join(f"{k} {v}" for k, v in sorted(count.items())))
print(f"score: {killed}/{len(done)} = {100.0 * killed / max(len(done), 1):.1f} % killed "
      f"(equivalent mutants not taken out)")
per = collections.defaultdict(collections.Counter)
for k, v in done.items():
    per[re.match(r"(.*?)\.x[_\u01c1]", k).group(1)][v] += 1
for module, c in sorted(per.items()):
    n = sum(c.values())
    k = c["killed"] + c["timeout"] + c["segfault"]
    print(f"  {module}: {k}/{n} = {100.0 * k / n:.1f} %")
print("surviving mutants (mutmut show NAME in this folder for the diff):")
for k, v in sorted(done.items()):
    if v not in ("killed", "timeout", "segfault"):
        print(f"  {k}: {v}")
EOF
