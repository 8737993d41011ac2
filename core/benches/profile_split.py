#!/usr/bin/env python3
"""Split a callgrind profile of `examples/decision` into environment steps, random draws and
the search (everything else), by each instruction's inline chain.

usage: core/benches/profile_split.py target/release/examples/decision WORKLOAD REPEATS
(it runs valgrind --dump-instr=yes itself; WORKLOAD is study, best or acrobot)

Each instruction's self cost is charged by walking its addr2line inline chain from the
innermost frame outwards: the first frame in core/src/env/ makes it an environment step, the
first in rand_xoshiro or core/src/rng.rs a random draw; the rest (mcts.rs, libm, core's
library code inlined into them) is the search. Rollouts (the evaluator) are reported apart
too: instructions whose chain passes through an `evaluate`.
"""
import collections
import re
import subprocess
import sys


def parse(path, binary):
    costs = collections.Counter()
    ob = None
    names = {}
    addr = 0
    skip_next = False
    want = False
    with open(path) as f:
        for line in f:
            line = line.rstrip("\n")
            if not line:
                continue
            c = line[0]
            if line.startswith("cob="):
                m = re.match(r"cob=\((\d+)\)(?: (.*))?", line)
                if m and m.group(2):
                    names[m.group(1)] = m.group(2)
                continue
            if line.startswith("ob="):
                m = re.match(r"ob=\((\d+)\)(?: (.*))?", line)
                if m.group(2):
                    names[m.group(1)] = m.group(2)
                ob = names.get(m.group(1))
                want = ob is not None and ob.endswith(binary)
                continue
            if line.startswith("calls="):
                skip_next = True
                continue
            if c.isdigit() or c in "+-*" or line.startswith("0x"):
                parts = line.split()
                p = parts[0]
                if p == "*":
                    pass
                elif p.startswith("+"):
                    addr += int(p[1:], 16) if p[1:].startswith("0x") else int(p[1:])
                elif p.startswith("-"):
                    addr -= int(p[1:], 16) if p[1:].startswith("0x") else int(p[1:])
                else:
                    addr = int(p, 16)
                if skip_next:
                    skip_next = False
                    continue
                if want and len(parts) >= 3:
                    costs[addr] += int(parts[2])
                continue
    return costs


def chains(binary, addrs):
    inp = "".join("%x\n" % a for a in addrs)
    out = subprocess.run(
        ["addr2line", "-a", "-i", "-f", "-C", "-e", binary],
        input=inp, capture_output=True, text=True, check=True,
    ).stdout.splitlines()
    result = {}
    cur = None
    i = 0
    while i < len(out):
        if out[i].startswith("0x"):
            cur = int(out[i], 16)
            result[cur] = []
            i += 1
            continue
        result[cur].append((out[i], out[i + 1]))
        i += 2
    return result


def classify(chain):
    kind = "search"
    for fn, loc in chain:
        if "/core/src/env/" in loc:
            kind = "env"
            break
        if "rand_xoshiro" in loc or "/core/src/rng.rs" in loc:
            kind = "draws"
            break
        if "/core/src/mcts.rs" in loc:
            break
    else:
        # An outlined libm function (Acrobot's sincos): the search's square roots are inlined.
        if chain and "/libm-" in chain[-1][1]:
            kind = "env"
    rollout = any("evaluate" in fn or "random_return" in fn for fn, _ in chain)
    return kind, rollout


def main():
    binary, workload, repeats = sys.argv[1], sys.argv[2], sys.argv[3]
    out = "/tmp/split-%s-%s.out" % (workload, repeats)
    subprocess.run(
        ["valgrind", "--tool=callgrind", "--dump-instr=yes", "--callgrind-out-file=" + out,
         binary, workload, repeats],
        check=True, capture_output=True,
    )
    total = None
    with open(out) as f:
        for line in f:
            if line.startswith("summary:") or line.startswith("totals:"):
                total = int(line.split()[1])
    costs = parse(out, binary.split("/")[-1])
    ch = chains(binary, sorted(costs))
    split = collections.Counter()
    for a, n in costs.items():
        kind, rollout = classify(ch.get(a, []))
        split[(kind, "rollout" if rollout else "tree")] += n
    inside = sum(costs.values())
    print("%s %s: total %.1f M (in the binary %.1f M)" % (workload, repeats, total / 1e6, inside / 1e6))
    for part in ["tree", "rollout"]:
        for kind in ["env", "draws", "search"]:
            n = split[(kind, part)]
            print("  %-7s %-6s %8.1f M  %5.1f %%" % (part, kind, n / 1e6, 100 * n / total))
    for kind in ["env", "draws", "search"]:
        n = split[(kind, "tree")] + split[(kind, "rollout")]
        print("  all     %-6s %8.1f M  %5.1f %%" % (kind, n / 1e6, 100 * n / total))
    print("  outside the binary (libc, loader) %.1f M" % ((total - inside) / 1e6))
    if len(sys.argv) > 4:
        # The search's costliest mcts.rs lines (the innermost mcts.rs frame of each chain).
        lines = collections.Counter()
        for a, n in costs.items():
            c = ch.get(a, [])
            if classify(c)[0] != "search":
                continue
            loc = next((l for _, l in c if "/core/src/mcts.rs" in l), c[0][1] if c else "?")
            lines[loc.split("/")[-1].split(" ")[0]] += n
        for loc, n in lines.most_common(int(sys.argv[4])):
            print("    %-28s %8.2f M" % (loc, n / 1e6))
        # By the chain of mcts.rs functions, innermost first.
        fns = collections.Counter()
        for a, n in costs.items():
            c = ch.get(a, [])
            if classify(c)[0] != "search":
                continue
            names = [f.split("::")[-1].split("<")[0] for f, l in c if "/core/src/mcts.rs" in l]
            fns[" < ".join(names) or (c[0][0][:40] if c else "?")] += n
        for k, n in fns.most_common(40):
            print("    %8.2f M  %s" % (n / 1e6, k))


main()
