#!/usr/bin/env bash
# Builds the tinyrl self-test firmware for each board, runs it under QEMU, and compares its
# lines part by part with `tinyrl selftest` on the host.
#
#   embedded/run.sh [BOARD...]     boards: lm3s6965evb mps2-an386 microbit (default: all)
#
# Prints `footprint BOARD flash=BYTES ram=BYTES stack=BYTES` per board (flash = text + data,
# ram = data + bss, stack = peak measured on the device) and exits 0 only when every board
# exited 0 and printed exactly the host's lines. Installs the thumb targets, QEMU and the
# ARM binutils when they are missing. Honours CARGO_TARGET_DIR.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
timeout_seconds=${QEMU_TIMEOUT:-120}
all_boards=(lm3s6965evb mps2-an386 microbit)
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

# The host's lines, once per size the boards need.
for board in "${boards[@]}"; do
  read -r _ _ size <<<"${spec[$board]}"
  file=$work/host-$size.txt
  [[ -f $file ]] && continue
  if ! (cd "$root" && cargo run --quiet --release -p tinyrl-host -- selftest --size "$size") >"$file" ||
    ! grep -q '^summary ' "$file"; then
    echo "FAIL host: 'tinyrl selftest --size $size' did not print its lines" >&2
    exit 1
  fi
done

failed=0
for board in "${boards[@]}"; do
  read -r target cpu size <<<"${spec[$board]}"
  # Built from inside embedded/ so that embedded/.cargo/config.toml (-Tlink.x) applies.
  (cd "$root/embedded" && cargo build --quiet --release --target "$target" --features "$board")
  elf=$target_dir/$target/release/tinyrl-firmware
  expected=$work/host-$size.txt

  status=0
  start=$(date +%s.%N)
  timeout "$timeout_seconds" qemu-system-arm -cpu "$cpu" -machine "$board" -nographic \
    -semihosting-config enable=on,target=native -kernel "$elf" \
    >"$work/$board.txt" 2> >(grep -v "Timer with period zero, disabling" >&2) || status=$?
  seconds=$(echo "$(date +%s.%N) - $start" | bc)

  # Part by part: every host line must appear, identical, in the firmware's output.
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

  read -r text data bss _ < <(arm-none-eabi-size "$elf" | tail -n 1)
  stack=$(sed -n 's/^stack \([0-9]*\)$/\1/p' "$work/$board.txt")
  echo "footprint $board flash=$((text + data)) ram=$((data + bss)) stack=${stack:-unknown}"

  if [[ $status -ne 0 || $mismatches -ne 0 ]]; then
    [[ $status -eq 124 ]] && echo "timeout $board: no exit within ${timeout_seconds}s"
    echo "FAIL $board size=$size exit=$status mismatches=$mismatches time=${seconds}s"
    failed=1
  else
    echo "ok $board size=$size parts=$(grep -c '^part ' "$expected") time=${seconds}s"
  fi
done
exit $failed
