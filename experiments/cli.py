"""What every command line here shares: argparse with its errors in one form."""

from __future__ import annotations

import argparse


class ArgumentParser(argparse.ArgumentParser):
    """argparse whose errors are one line, ``error: ... (see PROG --help)`` on stderr, exit status 2
    (argparse prints its whole usage first), the form of every other refusal of these commands."""

    def error(self, message):
        self.exit(2, f"error: {message} (see {self.prog} --help)\n")


PROPOSALS = ("mode", "gaussian")
"""``--proposal``'s choices: ``activeslam.slam.types.PROPOSALS``, repeated here so that
``--help`` needs no JAX import (tests/slam/test_proposal.py checks that they agree)."""


def add_proposal_flag(parser: argparse.ArgumentParser) -> None:
    """``--proposal {mode,gaussian}``: where a filter update puts a matched particle."""
    parser.add_argument("--proposal", choices=PROPOSALS, default="mode",
                        help="where an update puts a matched particle: at the matcher's pose (gmapping's ROS node, the "
                        "default) or at a draw from a Gaussian fit of the scan likelihood around it (docs/SLAM.md)")
