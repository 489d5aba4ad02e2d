#!/usr/bin/env python3
"""Runs the commands that markdown files show and compares their shown output, so the
docs cannot drift from the binary (tests/it/doc_commands.rs runs it on README.md,
docs/TUTORIAL.md and docs/RECIPES.md; .ci/run compares the `tandem run` ones).

    doccheck.py --tandem BIN (--skip-run | --only-run --recorded CMD=LOG...) FILE.md...

Blocks: a ```console block holds `$ COMMAND` lines, each followed by the output it shows;
a ```sh block holds commands only (`# comments` dropped, `\\` continues a line). Every
command must be a `tandem` command, unless the block is preceded by a line
`*Not run by the doc check: REASON*` (visible to the reader; the reason is required) or
by `<!-- ci:test -->` (.ci/run runs that one itself). A `$` line ending in `# exit N`
expects that exit status (default 0).

Each file's commands run in order in one scratch directory holding links to the
repository's kinematics/, docs/, datasets/ and models/, so the paths the docs use resolve
and the outputs stay out of the checkout. Shown output is compared with standard output
line by line, trailing spaces dropped; a `...` line stands for any number of lines, and
durations (`13.6 s`, `58.3 us`) and rates (`45228 pairs/s`) are masked.

`tandem run` takes minutes in the debug build, and doccheck never starts one: with
--skip-run those commands are left out and each is printed as `ci: COMMAND` (the test
checks that .ci/run records every one of them); with --only-run only they are checked,
each against --recorded CMD=LOG, the output of a run that .ci/run made anyway (a `tandem
run` shown without a recording fails).
"""

import argparse
import os
import re
import shlex
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINKS = ["kinematics", "docs", "datasets", "models"]
MASK = re.compile(r"\d+(\.\d+)?(?= ?(s|ms|us|pairs/s)\b)")


class Command:
    def __init__(self, path, line, text, shown, status, run):
        self.path, self.line, self.text = path, line, text
        self.shown, self.status, self.run = shown, status, run

    def where(self):
        return f"{os.path.relpath(self.path, ROOT)}:{self.line}"


def norm(cmd):
    return " ".join(cmd.split())


def strip_comment(line):
    """The line without a trailing `# comment` (a `#` at the start or after a space)."""
    m = re.search(r"(^|\s)#", line)
    return line[: m.start()].rstrip() if m else line.rstrip()


def parse(path):
    """The commands of PATH's console and sh blocks."""
    lines = open(path).read().split("\n")
    out, i, marker = [], 0, None
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(?:\*Not run by the doc check: (.+)\*|<!-- (ci:test) -->)$", line.strip())
        if m:
            marker = m.group(1) or m.group(2)
            if m.group(1) is not None and len(m.group(1).strip()) < 5:
                sys.exit(f"{path}:{i + 1}: `Not run by the doc check:` needs a reason")
        fence = re.match(r"^```(\w*)\s*$", line)
        if not fence:
            if line.strip() and not m:
                marker = None
            i += 1
            continue
        kind, start = fence.group(1), i + 1
        i += 1
        body = []
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        i += 1
        if kind not in ("console", "sh"):
            marker = None
            continue
        run = marker is None
        marker = None
        j = 0
        while j < len(body):
            text, first = body[j], start + j
            if kind == "console":
                if not text.startswith("$ "):
                    sys.exit(f"{path}:{first + 1}: console output before any `$ ` command")
                text = text[2:]
            elif not strip_comment(text).strip():
                j += 1
                continue
            while text.rstrip().endswith("\\") and j + 1 < len(body):
                j += 1
                text = text.rstrip()[:-1] + " " + body[j].strip()
            j += 1
            status = 0
            em = re.search(r"#\s*exit (\d+)\s*$", text)
            if em:
                status = int(em.group(1))
            text = strip_comment(text).strip()
            shown = []
            if kind == "console":
                while j < len(body) and not body[j].startswith("$ "):
                    shown.append(body[j])
                    j += 1
                while shown and not shown[-1].strip():
                    shown.pop()
            out.append(Command(path, first + 1, text, shown if kind == "console" else None, status, run))
    return out


def masked(lines):
    return [MASK.sub("#", l.rstrip()) for l in lines]


def matches(shown, actual):
    """Whether ACTUAL fits SHOWN, where a `...` line of SHOWN stands for any lines."""
    shown, actual = masked(shown), masked(actual)
    segs, cur = [], []
    for l in shown:
        if l.strip() == "...":
            segs.append(cur)
            cur = []
        else:
            cur.append(l)
    segs.append(cur)
    if len(segs) == 1:
        return shown == actual
    first, last, pos = segs[0], segs[-1], 0
    if actual[: len(first)] != first:
        return False
    pos = len(first)
    for seg in segs[1:-1]:
        k = pos
        while k + len(seg) <= len(actual) and actual[k : k + len(seg)] != seg:
            k += 1
        if k + len(seg) > len(actual):
            return False
        pos = k + len(seg)
    return not last or (len(actual) - len(last) >= pos and actual[len(actual) - len(last) :] == last)


def diff(c, actual):
    return (
        f"{c.where()}: `{c.text}` shows\n  " + "\n  ".join(c.shown) + "\nbut printed\n  " + "\n  ".join(actual[-100:])
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tandem", required=True)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--skip-run", action="store_true")
    g.add_argument("--only-run", action="store_true")
    ap.add_argument("--recorded", action="append", default=[])
    ap.add_argument("files", nargs="+")
    a = ap.parse_args()
    recorded = {}
    for r in a.recorded:
        cmd, _, log = r.rpartition("=")
        recorded[norm(cmd)] = log
    tandem = os.path.abspath(a.tandem)
    failures, ran, used = [], 0, set()
    for path in a.files:
        scratch = tempfile.mkdtemp(prefix="doccheck-")
        for d in LINKS:
            os.symlink(os.path.join(ROOT, d), os.path.join(scratch, d))
        for c in parse(path):
            if not c.run:
                continue
            argv = shlex.split(c.text)
            if argv[0] != "tandem":
                failures.append(f"{c.where()}: `{c.text}` is not a tandem command (mark its block `*Not run by the doc check: REASON*`)")
                continue
            is_run = "run" in argv[1:3]
            if is_run and a.skip_run:
                print(f"ci: {norm(c.text)}")
                continue
            if not is_run and a.only_run:
                continue
            if is_run and norm(c.text) not in recorded:
                failures.append(f"{c.where()}: `{c.text}` has no --recorded output (.ci/run must run it)")
                continue
            if norm(c.text) in recorded:
                used.add(norm(c.text))
                actual = open(recorded[norm(c.text)]).read().rstrip("\n").split("\n")
                status = c.status
            else:
                p = subprocess.run([tandem, *argv[1:]], cwd=scratch, capture_output=True, text=True)
                actual, status = p.stdout.rstrip("\n").split("\n"), p.returncode
                if status != c.status:
                    failures.append(f"{c.where()}: `{c.text}` exited {status}, expected {c.status}: {p.stderr.strip()}")
                    continue
            ran += 1
            if c.shown and not matches(c.shown, actual):
                failures.append(diff(c, actual))
    for cmd in recorded:
        if cmd not in used:
            failures.append(f"--recorded `{cmd}`: no file shows this command")
    for f in failures:
        print(f, file=sys.stderr)
    print(f"doccheck: {ran} commands checked, {len(failures)} failed")
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
