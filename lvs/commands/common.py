"""Options shared by the subcommands."""

from __future__ import annotations


def add_config_options(p):
    """Add ``--config`` and ``--calib`` to parser *p*."""
    p.add_argument("--config", metavar="FILE",
                   help="configuration YAML merged over the packaged defaults")
    p.add_argument("--calib", metavar="FILE",
                   help="calibration YAML written by `lvs calibrate`")


def config_from(args):
    """Load the configuration named by the parsed arguments."""
    from ..config import load_config

    return load_config(getattr(args, "config", None), getattr(args, "calib", None))
