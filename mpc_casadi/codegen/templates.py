"""The files of a generated folder that are not CasADi's: read from ``templates/``.

Templates mark their blanks as ``@NAME@``; :func:`render` fills every one and refuses to
leave any unfilled.
"""

from __future__ import annotations

import re
from importlib import resources

_BLANK = re.compile(r"@([A-Z0-9_]+)@")


def text(name: str) -> str:
    """A template file's text."""
    return (resources.files(__package__) / "templates" / name).read_text()


def render(name: str, **values: object) -> str:
    """The template ``name`` with each ``@KEY@`` replaced by ``values[KEY]``."""
    source = text(name)
    missing = set(_BLANK.findall(source)) - set(values)
    if missing:
        raise KeyError(f"template {name}: no value for {', '.join(sorted(missing))}")
    return _BLANK.sub(lambda m: str(values[m.group(1)]), source)
