"""The single exception type raised by every loader in :mod:`ipr_exp.data`."""

from __future__ import annotations


class DataError(ValueError):
    """A dataset file is missing, corrupt or inconsistent.

    Subclasses ``ValueError`` so callers that already catch bad-value errors keep working;
    messages always name the offending file so a broken run can be fixed without a debugger.
    """
