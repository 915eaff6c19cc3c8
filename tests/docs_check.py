#!/usr/bin/python3
"""Checks the documentation (README.md and docs/*.md) against the repository and the CLI.

  docs_check.py links   --source DIR
      every relative link and image in README.md and docs/*.md names a file (or folder) that
      exists, and every #anchor names a heading of its page (GitHub's heading slugs)
  docs_check.py options --source DIR --app build/volskin
      every command `volskin --help` lists, and every option `volskin --help` and each
      `volskin <command> --help` list, is named in docs/*.md; and no page of the documentation
      names an option (`--something`) that the CLI does not have, unless it is one of another
      tool's (FOREIGN_OPTIONS below)

Each problem is printed on one line naming the file, the line and the link or option; the exit
code is 1 when there is any, 0 otherwise. Run by ctest (docs_links_test, docs_options_test).
"""
import argparse
import pathlib
import re
import subprocess
import sys
import unicodedata

# Options of other tools that the documentation quotes (in commands for Chromium, Google
# Benchmark, Boost.Test, Slurm, CMake, ctest, the scripts and test tools). An option named here is
# not one volskin's CLI must have. Add to it when a page quotes another tool's option.
FOREIGN_OPTIONS = {
    # chromium
    "--headless", "--virtual-time-budget", "--dump-dom",
    # Google Benchmark (build/volskin_bench)
    "--benchmark_filter", "--benchmark_out", "--benchmark_out_format", "--benchmark_repetitions",
    # Boost.Test (the test executables)
    "--run_test", "--log_level",
    # Slurm (sbatch)
    "--array", "--cpus-per-task", "--dependency", "--export",
    # cmake and ctest
    "--build", "--target", "--test-dir", "--output-on-failure", "--install", "--prefix",
    # blender (the add-on's headless test)
    "--factory-startup", "--python-exit-code", "--python", "--enable-event-simulate",
    # scripts/install-deps.sh; tests/tools/preview_check.mjs and seams_check.mjs
    "--clang", "--fuzz", "--view-only", "--hash", "--size", "--screenshot", "--zoom", "--zoom-on", "--zoom-from",
}


def pages(source):
    """README.md and every docs/*.md, in a stable order."""
    return [source / "README.md"] + sorted((source / "docs").glob("*.md"))


def strip_code_blocks(text):
    """The text with fenced code blocks blanked (line numbers kept): links there are not links."""
    out, fenced = [], False
    for line in text.split("\n"):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            out.append("")
        else:
            out.append("" if fenced else line)
    return out


def slug(heading):
    """GitHub's anchor for a Markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"!\[[^\]]*\]\([^)]*\)", "", heading)
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link's text
    text = text.strip().lower()
    kept = []
    for ch in text:
        if ch in " -_" or ch.isalnum() or unicodedata.category(ch).startswith("M"):
            kept.append(ch)
    return "".join(kept).replace(" ", "-")


def anchors(path):
    """Every anchor GitHub gives the headings of a Markdown file (duplicates get -1, -2, …)."""
    seen, result = {}, set()
    for line in strip_code_blocks(path.read_text(encoding="utf-8")):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = slug(m.group(1))
        n = seen.get(base, 0)
        seen[base] = n + 1
        result.add(base if n == 0 else f"{base}-{n}")
    return result


LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def check_links(source):
    problems = []
    for page in pages(source):
        rel = page.relative_to(source)
        for number, line in enumerate(strip_code_blocks(page.read_text(encoding="utf-8")), 1):
            line = re.sub(r"`[^`]*`", lambda m: " " * len(m.group(0)), line)  # code spans
            for m in LINK.finditer(line):
                target = m.group(1)
                if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I):  # http:, https:, mailto:
                    continue
                path_part, _, anchor = target.partition("#")
                file = (page.parent / path_part).resolve() if path_part else page
                if not file.exists():
                    problems.append(f"{rel}:{number}: link '{target}': {path_part} does not exist")
                    continue
                if anchor and file.is_file() and file.suffix == ".md" and anchor not in anchors(file):
                    problems.append(f"{rel}:{number}: link '{target}': no heading with anchor "
                                    f"#{anchor} in {file.relative_to(source) if source in file.parents else file}")
    return problems


def help_text(app, *args):
    run = subprocess.run([str(app), *args, "--help"], capture_output=True, text=True, timeout=60)
    if run.returncode != 0:
        sys.exit(f"docs_check: '{app} {' '.join(args)} --help' failed (exit {run.returncode}): {run.stderr.strip()}")
    return run.stdout


def listed(text):
    """(subcommands, options) that a CLI11 help text lists."""
    commands, options, section = [], [], None
    for line in text.split("\n"):
        if re.match(r"^[A-Z][A-Za-z ]*:\s*$", line):
            section = line.strip().rstrip(":")
            continue
        if section == "Subcommands":
            m = re.match(r"^\s{2}([a-z][a-z0-9-]*)\s", line)
            if m:
                commands.append(m.group(1))
        elif section == "Options":
            m = re.match(r"^\s{2}((?:-[A-Za-z],)?--[A-Za-z][\w-]*|-[A-Za-z])\b", line)
            if m:
                options.extend(m.group(1).split(","))
    return commands, options


def check_options(source, app):
    top = help_text(app)
    commands, top_options = listed(top)
    if not commands:
        sys.exit(f"docs_check: '{app} --help' lists no subcommands: has its format changed?")
    by_command = {"": top_options}
    for command in commands:
        by_command[command] = listed(help_text(app, command))[1]
    cli_options = {o for opts in by_command.values() for o in opts}

    manual = "\n".join(p.read_text(encoding="utf-8") for p in sorted((source / "docs").glob("*.md")))
    problems = []
    for command in commands:
        if not re.search(rf"volskin {re.escape(command)}\b", manual):
            problems.append(f"docs/: command 'volskin {command}' (listed by volskin --help) is not named in any page")
    listing = {}  # option -> the help texts that list it
    for command, options in by_command.items():
        for option in options:
            listing.setdefault(option, []).append(f"volskin {command} --help" if command else "volskin --help")
    for option, where in listing.items():
        if not re.search(rf"(?<![\w-]){re.escape(option)}(?![\w-])", manual):
            problems.append(f"docs/: option '{option}' (listed by {', '.join(where)}) is not named in any page")

    for page in pages(source):
        rel = page.relative_to(source)
        for number, line in enumerate(page.read_text(encoding="utf-8").split("\n"), 1):
            for m in re.finditer(r"(?<![\w-])--[A-Za-z][\w-]*", line):
                option = m.group(0)
                if option not in cli_options and option not in FOREIGN_OPTIONS:
                    problems.append(f"{rel}:{number}: option '{option}' is not an option of the volskin CLI "
                                    f"(no '--help' lists it; another tool's option goes into FOREIGN_OPTIONS "
                                    f"in tests/docs_check.py)")
    return problems


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("check", choices=["links", "options"])
    parser.add_argument("--source", required=True, type=pathlib.Path)
    parser.add_argument("--app", type=pathlib.Path)
    args = parser.parse_args()
    source = args.source.resolve()
    if args.check == "links":
        problems = check_links(source)
    else:
        if not args.app:
            parser.error("options needs --app")
        problems = check_options(source, args.app)
    for p in problems:
        print(p)
    if problems:
        print(f"docs_check {args.check}: {len(problems)} problem(s)")
        return 1
    print(f"docs_check {args.check}: ok ({len(pages(source))} pages)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
