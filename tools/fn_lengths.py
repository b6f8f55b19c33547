#!/usr/bin/env python3
"""Lists the functions of src/cli/ longer than a limit (default 80 lines); exit 1 if any.

Usage: tools/fn_lengths.py [LIMIT]. A function runs from its `fn` line to the closing
brace at the same indentation."""
import glob
import re
import sys

limit = int(sys.argv[1]) if len(sys.argv) > 1 else 80
long = []
for f in sorted(glob.glob("src/cli/*.rs")):
    lines = open(f).read().split("\n")
    i = 0
    while i < len(lines):
        m = re.match(r"^(\s*)(pub(\(crate\))? )?fn (\w+)", lines[i])
        if m:
            indent = len(m.group(1))
            j = i + 1
            while j < len(lines) and not (
                lines[j].startswith(" " * indent + "}")
                and len(lines[j]) - len(lines[j].lstrip()) == indent
            ):
                j += 1
            n = j - i + 1
            if n > limit:
                long.append((n, f, m.group(4)))
            i = j
        i += 1
for n, f, name in sorted(long, reverse=True):
    print(f"{f}: {name}: {n} lines")
sys.exit(1 if long else 0)
