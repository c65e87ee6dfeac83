#!/bin/sh
# test_study_doc.sh KNEEBENCH SOURCE_DIR - docs/study.md documents every study key.
# The key table (solver/study/kb_study_schema.c) generates `kneebench config
# --defaults`; this walks that output (nested mappings and the loads.cycles
# sequence) into dotted key paths and checks that each one is the first cell
# of a table row of docs/study.md (`key` | default | meaning) whose default
# equals the generated one (quotes and spaces aside). It fails on a key added
# to the table but not to the page, and on a default changed in one place only.
set -u
kb=$1
src=$2
tmp=$(mktemp -d "${TMPDIR:-/tmp}/kb_studydoc.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$kb" config --defaults > "$tmp/defaults.yaml" || { echo "FAIL: config --defaults exited $?"; exit 1; }
exec python3 - "$tmp/defaults.yaml" "$src/docs/study.md" <<'PY'
import re, sys
defaults, doc = sys.argv[1], sys.argv[2]
keys = {}          # dotted path -> default text (first sequence element only)
stack = []         # (indent, name, is_sequence_element)
for line in open(defaults):
    if not line.strip() or line.lstrip().startswith('#'):
        continue
    body = line.rstrip('\n')
    ind = len(body) - len(body.lstrip(' '))
    body = body.lstrip(' ')
    item = body.startswith('- ')
    if item:
        body = body[2:]
        ind += 2
    key, _, val = body.partition(':')
    val = re.sub(r'\s+#.*$', '', val).strip()
    while stack and stack[-1][0] >= ind:
        stack.pop()
    if item and stack:
        # a sequence element: its keys live under "<parent>[]"
        stack[-1] = (stack[-1][0], stack[-1][1].rstrip('[]') + '[]', True)
    path = '.'.join(s[1] for s in stack)
    full = (path + '.' if path else '') + key
    if val == '':
        stack.append((ind, key, False))
        continue
    keys.setdefault(full, val)
if len(keys) < 40:
    print(f'FAIL: only {len(keys)} keys parsed from config --defaults'); sys.exit(1)
rows = {}
for line in open(doc):
    m = re.match(r'^\|\s*`([^`]+)`\s*\|\s*(.*?)\s*\|', line)
    if m:
        rows.setdefault(m.group(1), m.group(2).strip('`'))
norm = lambda s: s.replace('"', '').replace(' ', '').replace('`', '')
fail = 0
for k, v in keys.items():
    if k not in rows and v != '{}':
        print(f"FAIL: docs/study.md has no row for key '{k}' (default {v})"); fail = 1
    elif v == '{}' and not any(r.startswith(k + '.') for r in rows):
        print(f"FAIL: docs/study.md has no row for any key under '{k}'"); fail = 1
    elif v != '{}' and norm(rows[k]) != norm(v):
        print(f"FAIL: key '{k}': config --defaults says {v}, docs/study.md says {rows[k]}"); fail = 1
if not fail:
    print(f'ok: the {len(keys)} keys of config --defaults are documented in docs/study.md with their defaults')
sys.exit(fail)
PY
