"""Print the README's set-up commands, one a line: the lines of its first fenced ``bash`` block.

``.ci/run`` runs what this prints, so that CI runs the commands a visitor reads, as written.
Blank lines and comments in the block are skipped. Exits 1 (with a message) when the README
has no such block, the block holds no command, or (``--count N``) not exactly N commands.

Usage: ``python3 .ci/readme_commands.py [--count N] [README.md]``
"""

import argparse
import re
import sys
from pathlib import Path

_FENCE = re.compile(r"^(?P<indent> {0,3})(?P<fence>`{3,}|~{3,})[ \t]*(?P<info>[^\n`]*)$")


def readme_commands(text):
    """The command lines of the first fenced code block whose info string is ``bash``.

    Parameters
    ----------
    text : str
        A Markdown document.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        If there is no ``bash`` block, it is not closed, or it holds no command.
    """
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        fence, body = m["fence"], []
        for j in range(i + 1, len(lines)):
            close = _FENCE.match(lines[j])
            if close and close["fence"][0] == fence[0] and len(close["fence"]) >= len(fence) and not close["info"]:
                break
            body.append(lines[j])
        else:
            raise ValueError(f"the code block opened on line {i + 1} is never closed")
        if m["info"].split()[:1] == ["bash"]:
            commands = [b.strip() for b in body if b.strip() and not b.strip().startswith("#")]
            if not commands:
                raise ValueError(f"the bash block on line {i + 1} holds no command")
            return commands
        i = j + 1                                    # past a block of another language
    raise ValueError("no fenced bash block (```bash) found")


def main(argv=None):
    """Print the commands; return the exit status."""
    parser = argparse.ArgumentParser(description="Print the lines of the README's first bash block.")
    parser.add_argument("readme", nargs="?", default="README.md")
    parser.add_argument("--count", type=int, help="fail unless the block holds exactly this many commands")
    args = parser.parse_args(argv)
    path = Path(args.readme)
    try:
        commands = readme_commands(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        print(f"{path}: {exc}", file=sys.stderr)
        return 1
    if args.count is not None and len(commands) != args.count:
        print(f"{path}: the first bash block holds {len(commands)} commands, not {args.count}:\n  "
              + "\n  ".join(commands), file=sys.stderr)
        return 1
    print("\n".join(commands))
    return 0


if __name__ == "__main__":
    sys.exit(main())
