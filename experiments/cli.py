"""What every command line here shares: argparse with its errors in one form."""

from __future__ import annotations

import argparse


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``error: ... (see PROG --help)`` on stderr, exit status 2
    (argparse prints its whole usage first), the form of every other refusal of these commands."""

    def error(self, message):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")
