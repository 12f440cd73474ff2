"""Command-line mistakes in one line with a hint: "did you mean" for subcommands, flags and
choices, and errors of scenario keys that a flag set named by that flag.

``CliParser`` is the ``argparse.ArgumentParser`` of ``covtrack`` and of every subcommand: a
subcommand's parser itself refuses an argument it does not know (argparse leaves that to the
top-level parser, which then blamed ``covtrack`` and printed its usage), and an error is one
line on stderr, ``covtrack: error: ...`` with the closest names (``difflib``) and the
``--help`` to read, exit status 2.  ``blame_flag`` turns ``base.toml: faults.loss: must be
in [0, 0.95], got 1.5`` into ``--loss 1.5: faults.loss: must be in [0, 0.95], got 1.5`` when
``--loss`` gave the value (``cli_args.flag_keys``: which key each flag sets).
"""

from __future__ import annotations

import argparse
import difflib
import re
import sys

from covtrack.common.scenario.schema import ScenarioError


def _closest(word: str, names) -> list[str]:
    return difflib.get_close_matches(word, list(names), n=3, cutoff=0.6)


def _mean(close: list[str]) -> str:
    return f"; did you mean {' or '.join(close)}?" if close else ""


class CliParser(argparse.ArgumentParser):
    def parse_known_args(self, args=None, namespace=None):
        self.argv = list(sys.argv[1:] if args is None else args)
        ns, extras = super().parse_known_args(args, namespace)
        if extras:  # a subcommand's own mistake, named with its own flags
            self.error(f"unrecognized arguments: {' '.join(extras)}")
        return ns, extras

    def hint(self, message: str) -> str:
        """``message`` with what the user probably meant."""
        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)$", message)
        if choice:
            word, names = choice.group(1), re.findall(r"'([^']*)'", choice.group(2))
            what = "a subcommand" if message.startswith("argument SUBCOMMAND") else None
            head = (f"{word!r} is not {what}" if what else
                    message[:choice.start()] + f"invalid choice {word!r} (choose from "
                    + ", ".join(names) + ")")
            return head + _mean(_closest(word, names))
        unknown = re.match(r"unrecognized arguments: (.*)$", message)
        if unknown:
            flags = [a for a in self._option_string_actions if a.startswith("--")]
            close = [c for w in unknown.group(1).split() if w.startswith("-")
                     for c in _closest(w.split("=")[0], flags)]
            return message + _mean(list(dict.fromkeys(close)))
        if message.endswith("required: SUBCOMMAND"):  # `covtrack --verison`: what was meant
            unknown = [a for a in getattr(self, "argv", []) if a.startswith("-")
                       and a.split("=")[0] not in self._option_string_actions]
            if unknown:
                return self.hint(f"unrecognized arguments: {' '.join(unknown)}")
        return message

    def error(self, message: str):
        """One line, ``covtrack: error: ...`` and the --help to read; exit status 2."""
        print(f"covtrack: error: {self.hint(message)} (see {self.prog} --help)",
              file=sys.stderr)
        sys.exit(2)


def blame_flag(exc: ScenarioError, flags: dict[str, str]) -> ScenarioError:
    """``exc`` about a scenario key that a command-line flag set, named by the flag instead of
    the file: ``flags`` is ``{key: "--flag value"}`` (``cli_args.flag_keys``)."""
    text = str(exc)
    for key, flag in sorted(flags.items(), key=lambda kv: -len(kv[0])):  # kill[0] before kill
        at = text.find(f": {key}: ")
        if at >= 0:
            return ScenarioError(f"{flag}: {text[at + 2:]}")
    return exc
