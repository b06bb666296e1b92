"""Errors of the bag package; the command line maps every BagError to exit code 1 (invalid bag)."""


class BagError(Exception):
    """Base class: a bag cannot be read, written or played as asked. The message names file and cause."""


class InvalidBagError(BagError, ValueError):
    """The file is not a readable MCAP bag (truncated, corrupt, not MCAP, no summary)."""


class BagWriteError(BagError, OSError):
    """Writing the bag failed; what was flushed before stays readable."""


class DiskFullError(BagWriteError):
    """No space left (ENOSPC / EDQUOT / EFBIG): recording stopped, the file ends at the last flush."""


class TopicTypeChangedError(BagError):
    """A topic already recorded with one type was offered with another; its new messages are refused."""
