#!/usr/bin/env bash
# usage: ab.sh BIN_A BIN_B [ROUNDS]  — CPU time (task-clock, ms) of whole `driftsweep run`s, A and B
# alternating, ROUNDS rounds of `perf stat -r 5` per binary and run; prints the medians per run.
A=$1; B=$2; R=${3:-6}
cd "$(dirname "$0")/.."
declare -A res
for round in $(seq $R); do
  for sc in "tl_ref two_lanes reference" "tl_cln two_lanes clean" "ps_ref paper_stop reference" "ps_cln paper_stop clean"; do
    set -- $sc
    for which in A B; do
      bin=$A; [ $which = B ] && bin=$B
      ms=$(perf stat -x, -e task-clock -r 5 $bin run --scene sweeps/scenes/$2.json --profile $3 --out /tmp/ab.$$.$which 2>&1 >/dev/null | grep task-clock | cut -d, -f1)
      res[$1.$which]="${res[$1.$which]} $ms"
    done
  done
done
for n in tl_ref tl_cln ps_ref ps_cln; do
  a=$(echo ${res[$n.A]} | tr ' ' '\n' | sort -g | awk '{v[NR]=$1} END{print v[int((NR+1)/2)]}')
  b=$(echo ${res[$n.B]} | tr ' ' '\n' | sort -g | awk '{v[NR]=$1} END{print v[int((NR+1)/2)]}')
  printf "%-7s A %7.2f ms  B %7.2f ms  B/A %.3f\n" $n $a $b $(echo "$b / $a" | bc -l)
done
rm -rf /tmp/ab.$$.*
