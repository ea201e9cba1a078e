"""What a reader found suspicious but could read (e.g. TRC rows shorter than the header), as
Python warnings of one category: the capture pipeline collects them for its console and
summary.json; a direct caller sees them as warnings on stderr."""
from __future__ import annotations

import warnings
from contextlib import contextmanager
from typing import Iterator


class InputWarning(UserWarning):
    """A reader's remark about its input file (the message opens with the file)."""


def warn_input(message: str) -> None:
    warnings.warn(message, InputWarning, stacklevel=3)


@contextmanager
def collect_input_warnings() -> Iterator[list[str]]:
    """Collects the InputWarnings raised in the block into the yielded list (not shown)."""
    found: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputWarning)
        yield found
    for w in caught:
        if issubclass(w.category, InputWarning):
            found.append(str(w.message))
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
