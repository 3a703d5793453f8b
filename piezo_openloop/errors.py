"""Every error type of the package, in one place (no imports from the package).

All derive from :class:`UserError`: a problem with what the user asked for or gave (a
file, a parameter, a record), whose message is one line naming the thing at fault.  The
command line prints it as is and exits with status 2; library callers catch the specific
type.  The ``ValueError``/``RuntimeError`` bases are kept for callers that catch those.
"""

from __future__ import annotations


class UserError(Exception):
    """A problem with what the user asked for; printed as one line, exit status 2."""


class ParamsError(UserError, ValueError):
    """A params file or value is malformed; the message names the file or parameter."""


class RunDataError(UserError, ValueError):
    """A bag or CSV file is missing, malformed or inconsistent.

    The message is one line naming the file and the topic, column or row at fault.
    """


class IdentificationError(UserError, ValueError):
    """A record cannot identify the asked-for part; the message names the run and what
    is missing."""


class CommandError(UserError):
    """A subcommand cannot do what was asked; the message says why."""


class GraphError(UserError, RuntimeError):
    """The node graph did not complete the run; the message says which node and where
    its log is."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP to a command: raised in the main thread so that every
    ``finally`` runs (nodes stopped, bag finalized); ``signum`` is the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


__all__ = [
    "CommandError",
    "GraphError",
    "IdentificationError",
    "Interrupted",
    "ParamsError",
    "RunDataError",
    "UserError",
]
