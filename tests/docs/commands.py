#!/usr/bin/env python3
"""Checks the example programs' command lines quoted in the docs against the programs: each
`maskrl-nav SUBCOMMAND ...` or `maskrl-harvest SUBCOMMAND ...` in a shell code block of
README.md or docs/ (continuation lines joined) must name a subcommand the program has, and
every --option it passes must be one that subcommand's --help lists. A quoted command that has
drifted from the program fails here with FILE:LINE and the option. Shell variables and text
after a comment sign are skipped; options after a pipe, ';', '&&' or a redirection belong to
another command and are skipped too.
Usage: commands.py SOURCE_DIR PROGRAM..."""
import pathlib
import re
import shlex
import subprocess
import sys

FENCE = re.compile(r"^\s*(```|~~~)\s*(\w*)")


def shell_blocks(path):
    """(line number, command) for each command of each sh/bash/console block, continuation
    lines joined, and for each inline code span outside the blocks."""
    fenced, lang, pending, start = False, "", "", 0
    for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        m = FENCE.match(line)
        if m:
            fenced, lang = (not fenced), (m.group(2) if not fenced else "")
            pending = ""
            continue
        if not fenced:
            for span in re.findall(r"`([^`]+)`", line):
                yield number, span
            continue
        if lang not in ("sh", "bash", "console", "shell", ""):
            continue
        text = line.split(" #")[0] if not line.lstrip().startswith("#") else ""
        if not pending:
            start = number
        if text.rstrip().endswith("\\"):
            pending += text.rstrip()[:-1] + " "
            continue
        yield start, pending + text
        pending = ""


def options_of(program, sub, cache={}):
    """The long options a subcommand's --help lists (None if it has no such subcommand)."""
    key = (program, sub)
    if key not in cache:
        run = subprocess.run([program, sub, "--help"], capture_output=True, text=True)
        if run.returncode != 0:
            cache[key] = None
        else:
            cache[key] = set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", run.stdout))
    return cache[key]


def words_after(command, name):
    """Each quoted invocation of program `name` in a shell line: its words up to the end of that
    command (a pipe, ';', '&&', '||' or a redirection)."""
    try:
        words = shlex.split(command, posix=True)
    except ValueError:
        words = command.split()
    for i, w in enumerate(words):
        if "=" in w or pathlib.PurePath(w).name != name:
            continue  # `nav=build/examples/maskrl-nav` names it, does not run it
        rest = []
        for v in words[i + 1:]:
            if v in ("|", ";", "&&", "||", "&") or v.startswith((">", "<", "2>")):
                break
            rest.append(v)
        yield rest


def main():
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    root = pathlib.Path(sys.argv[1]).resolve()
    programs = {pathlib.Path(p).name: p for p in sys.argv[2:]}
    files = [root / "README.md"] + sorted((root / "docs").rglob("*.md"))
    problems, checked = [], 0
    for f in files:
        for number, command in shell_blocks(f):
            for name, program in programs.items():
                for words in words_after(command, name):
                    where = f"{f.relative_to(root)}:{number}"
                    if not words or words[0].startswith("-"):
                        continue
                    if "/" in words[0] or "=" in words[0]:
                        continue  # a path or an assignment: the program is another's argument
                    sub = words[0]
                    if "$" in sub:
                        continue
                    checked += 1
                    for alternative in sub.split("|"):  # `train|eval --physics ode`: each
                        known = options_of(program, alternative)
                        if known is None:
                            problems.append(f"{where}: {name} has no subcommand '{alternative}'")
                            continue
                        for w in words[1:]:
                            flag = w.split("=", 1)[0]
                            if re.fullmatch(r"--[a-z][a-z0-9-]*", flag) and flag not in known:
                                problems.append(f"{where}: {name} {alternative} has no option {flag}")
    # the docs quote about a hundred such lines (102 on 2026-12-25): far fewer means the
    # scan stopped finding them (a moved folder, a changed fence), and then it checks nothing
    if checked < 50:
        problems.append(f"only {checked} command lines of {', '.join(programs)} found in the "
                        "docs (expected 50 or more): the scan no longer finds them")
    for p in problems:
        print(p, file=sys.stderr)
    print(f"commands: {checked} quoted command lines of {', '.join(programs)}, "
          f"{len(problems)} problem(s)")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
