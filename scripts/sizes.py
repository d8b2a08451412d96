#!/usr/bin/env python3
"""Source-size limits of the style guide: no file under src/ over 600 non-blank lines and no
function over 100 lines, test modules (`#[cfg(test)] mod ...`) excluded. Prints each
offender and exits 1 when there is one. Usage: scripts/sizes.py [--max-file N] [--max-fn N]"""
import argparse, pathlib, re, sys

FN = re.compile(r'^\s*(pub(\([^)]*\))?\s+)?(const\s+)?(async\s+)?(unsafe\s+)?(extern\s+"[^"]*"\s+)?fn\s+(\w+)')


def strip_tests(lines):
    """The lines before a `#[cfg(test)]` module (test modules sit at the end of a file)."""
    for k, line in enumerate(lines):
        if line.strip() == "#[cfg(test)]" and k + 1 < len(lines) and re.match(r'\s*mod\s', lines[k + 1]):
            return lines[:k]
    return lines


def functions(lines):
    """(name, first line, length) of each fn with a body, by brace matching (strings and
    comments are rare enough in braces' way here to ignore, char literals are skipped)."""
    out = []
    for k, line in enumerate(lines):
        m = FN.match(line)
        if not m:
            continue
        depth, started = 0, False
        for j in range(k, len(lines)):
            text = re.sub(r"'[{}]'", "", lines[j].split("//")[0])
            text = re.sub(r'"(\\.|[^"\\])*"', '""', text)
            if not started and ";" in text and "{" not in text:
                break  # a declaration without a body (trait method)
            for ch in text:
                if ch == "{":
                    depth += 1
                    started = True
                elif ch == "}":
                    depth -= 1
            if started and depth == 0:
                out.append((m.group(7), k + 1, j - k + 1))
                break
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-file", type=int, default=600)
    ap.add_argument("--max-fn", type=int, default=100)
    ap.add_argument("root", nargs="?", default=str(pathlib.Path(__file__).resolve().parent.parent / "src"))
    a = ap.parse_args()
    bad = 0
    for path in sorted(pathlib.Path(a.root).rglob("*.rs")):
        lines = strip_tests(path.read_text().splitlines())
        n = sum(1 for l in lines if l.strip())
        if n > a.max_file:
            print(f"{path}: {n} non-blank lines (limit {a.max_file})")
            bad += 1
        for name, first, length in functions(lines):
            if length > a.max_fn:
                print(f"{path}:{first}: fn {name} is {length} lines (limit {a.max_fn})")
                bad += 1
    sys.exit(1 if bad else 0)


if __name__ == "__main__":
    main()
