"""The one error type of the run-data IO layer."""

from __future__ import annotations


class RunDataError(ValueError):
    """A bag or CSV file is missing, malformed or inconsistent.

    The message is one line naming the file and the topic, column or row at fault, so
    that a command-line tool can print it as is and exit with status 2.
    """
