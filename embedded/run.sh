#!/usr/bin/env bash
# Builds tinyrl's firmware for each board and runs it under QEMU: the self-test, compared part
# by part with `tinyrl selftest`; the examples (custom-env, grid-agent, acrobot-controller),
# compared line by line with the same examples run on the host (acrobot-controller with
# `tinyrl play` on the same weights); and the instruction counts of the core's operations.
#
#   embedded/run.sh [BOARD...]     boards: lm3s6965evb mps2-an386 microbit (default: all)
#
# Prints, per board:
#   footprint BOARD flash=BYTES ram=BYTES stack=BYTES           the self-test
#   ok BOARD size=SIZE parts=N time=SECONDS
#   footprint BOARD/EXAMPLE flash=BYTES ram=BYTES stack=BYTES   each example
#   ok BOARD/EXAMPLE lines=N time=SECONDS
#   instructions BOARD OPERATION N                              under qemu -icount shift=0
# (flash = text + data, ram = data + bss, stack = peak measured on the device), and exits 0
# only when every firmware exited 0, printed exactly the host's lines and kept within its flash
# budget (the M4F self-test 60 KB, grid-agent 12 KB). The acrobot actor is
# trained first: `tinyrl train --env acrobot --algo actor-critic-lambda --runs 1
# --table-size 4096 --export FILE` (48 KB of weights, which fit every board's flash).
# With TOP_SYMBOLS=N it also prints each firmware's N largest symbols in flash, as
#   symbol BOARD[/EXAMPLE] BYTES NAME
# Installs the thumb targets, QEMU and the ARM binutils when they are missing. Honours
# CARGO_TARGET_DIR.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
timeout_seconds=${QEMU_TIMEOUT:-120}
all_boards=(lm3s6965evb mps2-an386 microbit)
examples=(custom-env grid-agent acrobot-controller)
boards=("$@")
[[ ${#boards[@]} -gt 0 ]] || boards=("${all_boards[@]}")

# board -> "target cpu size"
declare -A spec=(
  [lm3s6965evb]="thumbv7m-none-eabi cortex-m3 full"
  [mps2-an386]="thumbv7em-none-eabihf cortex-m4 full"
  [microbit]="thumbv6m-none-eabi cortex-m0 small"
)
for board in "${boards[@]}"; do
  [[ -n ${spec[$board]:-} ]] || { echo "unknown board '$board': allowed are ${all_boards[*]}" >&2; exit 2; }
done

# --- what the script needs ---------------------------------------------------------------
installed=$(rustup target list --installed)
for board in "${boards[@]}"; do
  read -r target _ _ <<<"${spec[$board]}"
  grep -qx "$target" <<<"$installed" || { rustup target add "$target"; installed+=$'\n'$target; }
done
if ! command -v qemu-system-arm >/dev/null || ! command -v arm-none-eabi-size >/dev/null; then
  sudo=; [[ $(id -u) -eq 0 ]] || sudo=sudo
  $sudo apt-get update
  $sudo apt-get install -y qemu-system-arm binutils-arm-none-eabi
fi

target_dir=${CARGO_TARGET_DIR:-$root/embedded/target}
[[ $target_dir = /* ]] || target_dir=$PWD/$target_dir
export CARGO_TARGET_DIR=$target_dir
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# --- the host's lines ----------------------------------------------------------------------
tinyrl() { (cd "$root" && cargo run --quiet --release -p tinyrl-host -- "$@"); }
for board in "${boards[@]}"; do
  read -r _ _ size <<<"${spec[$board]}"
  file=$work/host-$size.txt
  [[ -f $file ]] && continue
  if ! tinyrl selftest --size "$size" >"$file" || ! grep -q '^summary ' "$file"; then
    echo "FAIL host: 'tinyrl selftest --size $size' did not print its lines" >&2
    exit 1
  fi
done
export TINYRL_WEIGHTS=$target_dir/acrobot.weights
mkdir -p "$target_dir"
tinyrl train --env acrobot --algo actor-critic-lambda --runs 1 --table-size 4096 \
  --export "$TINYRL_WEIGHTS" >/dev/null
tinyrl play --weights "$TINYRL_WEIGHTS" --episodes 10 --seed 0 >"$work/host-acrobot-controller.txt"
for example in custom-env grid-agent; do
  (cd "$root/embedded" && cargo run --quiet --release --example "$example") >"$work/host-$example.txt"
done

# --- the boards ----------------------------------------------------------------------------
# run BOARD ELF OUTPUT [QEMU OPTION...]: runs ELF under QEMU; sets `status` and `seconds`.
run() {
  local board=$1 elf=$2 output=$3 cpu
  shift 3
  read -r _ cpu _ <<<"${spec[$board]}"
  status=0
  local start
  start=$(date +%s.%N)
  timeout "$timeout_seconds" qemu-system-arm -cpu "$cpu" -machine "$board" -nographic "$@" \
    -semihosting-config enable=on,target=native -kernel "$elf" \
    >"$output" 2> >(grep -v "Timer with period zero, disabling" >&2) || status=$?
  seconds=$(echo "$(date +%s.%N) - $start" | bc)
  [[ $status -ne 124 ]] || echo "timeout $board: $elf did not exit within ${timeout_seconds}s"
}

# footprint NAME ELF OUTPUT: the `footprint` line of a firmware; sets `flash`.
footprint() {
  local text data bss stack
  read -r text data bss _ < <(arm-none-eabi-size "$2" | tail -n 1)
  stack=$(sed -n 's/^stack \([0-9]*\)$/\1/p' "$3")
  flash=$((text + data))
  echo "footprint $1 flash=$flash ram=$((data + bss)) stack=${stack:-unknown}"
  local shown=0 size kind name
  while [[ $shown -lt ${TOP_SYMBOLS:-0} ]] && read -r _ size kind name; do
    [[ $kind == [bB] ]] && continue # .bss costs no flash
    echo "symbol $1 $((16#$size)) $name"
    shown=$((shown + 1))
  done < <(arm-none-eabi-nm --size-sort --print-size --demangle --reverse-sort "$2")
}

# Flash budgets that guard against growth: the M4F self-test within 60 KB and grid-agent
# within 12 KB on every board (issue 13's goals). With the search in f32, grid-agent links no
# software f64 routine but an addition, a conversion and a few comparisons (the episode's
# return and the settings' checks).
declare -A budget=([mps2-an386]=61440 [lm3s6965evb/grid-agent]=12288
  [mps2-an386/grid-agent]=12288 [microbit/grid-agent]=12288)
# over_budget NAME: true (and says so) when the firmware just measured exceeds its budget.
over_budget() {
  [[ -n ${budget[$1]:-} && $flash -gt ${budget[$1]} ]] || return 1
  echo "over budget $1: flash=$flash, at most ${budget[$1]}"
}

failed=0
for board in "${boards[@]}"; do
  read -r target cpu size <<<"${spec[$board]}"
  # Built from inside embedded/ so that embedded/.cargo/config.toml (-Tlink.x) applies.
  build() { (cd "$root/embedded" && cargo build --quiet --release --target "$target" --features "$board" "$@"); }

  # The self-test, part by part: every host line must appear, identical, in its output.
  build --bin tinyrl-firmware
  elf=$target_dir/$target/release/tinyrl-firmware
  expected=$work/host-$size.txt
  run "$board" "$elf" "$work/$board.txt"
  grep -E '^(part|summary) ' "$work/$board.txt" >"$work/$board.lines" || true
  mismatches=0
  while read -r line; do
    key=${line% *} # the line without its digest
    [[ $line == summary* ]] && key=${line%% digest=*}
    got=$(grep -F -m1 -- "$key " "$work/$board.lines" || true)
    if [[ $got != "$line" ]]; then
      echo "mismatch $board: host '$line', firmware '${got:-<missing>}'"
      mismatches=$((mismatches + 1))
    fi
  done <"$expected"
  if [[ $(wc -l <"$work/$board.lines") -ne $(wc -l <"$expected") ]]; then
    echo "mismatch $board: $(wc -l <"$work/$board.lines") lines from the firmware, $(wc -l <"$expected") from the host"
    mismatches=$((mismatches + 1))
  fi
  grep '^error ' "$work/$board.txt" || true
  footprint "$board" "$elf" "$work/$board.txt"
  if over_budget "$board"; then mismatches=$((mismatches + 1)); fi
  if [[ $status -ne 0 || $mismatches -ne 0 ]]; then
    echo "FAIL $board size=$size exit=$status mismatches=$mismatches time=${seconds}s"
    failed=1
  else
    echo "ok $board size=$size parts=$(grep -c '^part ' "$expected") time=${seconds}s"
  fi

  # The examples, line by line (all but the board's `stack` line).
  for example in "${examples[@]}"; do
    build --example "$example"
    elf=$target_dir/$target/release/examples/$example
    out=$work/$board-$example.txt
    run "$board" "$elf" "$out"
    footprint "$board/$example" "$elf" "$out"
    if [[ $status -eq 0 ]] && ! over_budget "$board/$example" && diff <(grep -v '^stack ' "$out") "$work/host-$example.txt" >"$work/diff"; then
      echo "ok $board/$example lines=$(wc -l <"$work/host-$example.txt") time=${seconds}s"
    else
      sed 's/^/  /' "$work/diff"
      echo "FAIL $board/$example exit=$status time=${seconds}s"
      failed=1
    fi
  done

  # Instruction counts: deterministic under -icount, so no host comparison; the board checks
  # its counter on a loop of known length.
  build --example instructions
  out=$work/$board-instructions.txt
  run "$board" "$target_dir/$target/release/examples/instructions" "$out" -icount shift=0
  sed -n "s/^instructions /instructions $board /p" "$out"
  read -r _ _ want got < <(grep '^check spin ' "$out" || echo "- - 0 -1")
  # Within one SysTick tick (at most 80 instructions on these boards).
  if [[ $status -eq 0 && $(grep -c '^instructions ' "$out") -eq 6 && $((got - want)) -ge -100 && $((got - want)) -le 100 ]]; then
    echo "ok $board/instructions check=$got/$want time=${seconds}s"
  else
    echo "FAIL $board/instructions exit=$status check=$got/$want"
    failed=1
  fi
done
exit $failed
