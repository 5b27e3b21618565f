"""The Jinja environment every engine renders its input with (``templates/``).

Only numbers reach an input file: the ``num`` filter renders a finite real number as
exact text and ``int`` an integer, and refuse anything else (LAMMPS has a ``shell``
command, so no text may pass); ``StrictUndefined`` refuses a value the renderer forgot.
The LAMMPS decks (``wrapper.run.lammps.deck``) and MUSEN's job script
(``wrapper.run.musen.scene``, with a ``path`` filter of its own) use it.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Any

import jinja2
import numpy as np

from wrapper.fileio import fmt, fmt_all

#: A template every installation has: where it lies is the template folder.
_MARKER = "compress.lmp.j2"


def _template_dir() -> Path:
    """The templates shipped with the package (``wrapper/templates`` once installed) or,
    in a checkout (an editable install), the top-level ``templates/`` folder."""
    package = Path(__file__).resolve().parents[1]  # wrapper/ (this file: wrapper/run/templating.py)
    for folder in (package / "templates", package.parent / "templates"):
        if (folder / _MARKER).is_file():
            return folder
    raise FileNotFoundError(f"the deck templates are missing: neither {package / 'templates'} nor "
                            f"{package.parent / 'templates'} holds {_MARKER}")


def _num(value: Any) -> str:
    """Jinja filter: a finite real number as exact text; anything else is refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"only numbers may be rendered into a LAMMPS deck, got {value!r}")
    if not math.isfinite(value):
        raise TypeError(f"non-finite number {value!r} cannot be rendered into a LAMMPS deck")
    return fmt(value) if isinstance(value, (float, np.floating)) else str(int(value))


def _num_row(row: Any) -> str:
    """Jinja filter: a row of numbers, each as :func:`_num` renders it and followed by a
    space (what ``{% for v in row %}{{ v | num }} {% endfor %}`` gives, at a fraction of
    its cost for the thousands of ``bond_coeff`` lines of a deck)."""
    if all(type(v) is float for v in row) and all(map(math.isfinite, row)):
        return "".join([t + " " for t in fmt_all(row)])    # _num's text for a finite float
    return "".join([_num(v) + " " for v in row])    # (its checks and messages otherwise)


def _int(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"only integers may be rendered here, got {value!r}")
    return str(int(value))


@lru_cache(maxsize=1)
def environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(_template_dir())),
        undefined=jinja2.StrictUndefined,
        autoescape=False,
        keep_trailing_newline=True,
    )
    env.filters["num"] = _num
    env.filters["num_row"] = _num_row
    env.filters["int"] = _int
    return env
