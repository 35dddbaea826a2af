"""The one error type of the dataset package: a sentence naming the file or input at fault."""

from __future__ import annotations


class DatasetError(ValueError):
    """A missing, damaged or inconsistent dataset file, or a bad dataset argument.

    The message is one sentence meant for the user and names the file involved, so a failure
    deep inside a DataLoader worker still says which file to look at.
    """
