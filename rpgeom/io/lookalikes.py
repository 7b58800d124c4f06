"""Identifiers that Python's parser would silently fold onto other names.

Python applies Unicode NFKC normalisation to every identifier it parses (PEP 3131), so
``Ｌ1`` (full-width L), ``𝐋1`` (mathematical bold), ``ℓam`` (script l), ``ｓｉｎ`` and a letter
followed by a combining accent read as ``L1``, ``lam``, ``sin`` and the composed letter.
:func:`folded_identifiers` finds them in a text before it is parsed, so that the expression
parser (:mod:`rpgeom.io.expressions`) can refuse them: a name is the characters typed.
"""

from __future__ import annotations

import unicodedata

__all__ = ["identifier_runs", "folded_identifiers"]


def identifier_runs(text: str) -> list[tuple[int, str]]:
    """The runs of identifier characters in ``text`` as Python's tokenizer groups them (a
    start character, then continuation characters, combining marks included), with their
    offsets; a run that starts with a digit is part of a number, not an identifier."""
    runs, i = [], 0
    while i < len(text):
        if not ("a" + text[i]).isidentifier():
            i += 1
            continue
        j = i + 1
        while j < len(text) and ("a" + text[j]).isidentifier():
            j += 1
        if text[i].isidentifier():
            runs.append((i, text[i:j]))
        i = j
    return runs


def folded_identifiers(text: str) -> list[tuple[int, str, str]]:
    """``(offset, identifier, what NFKC makes of it)`` for each identifier of ``text`` that
    NFKC normalisation changes, in order."""
    out = []
    for start, word in identifier_runs(text):
        folded = unicodedata.normalize("NFKC", word)
        if folded != word:
            out.append((start, word, folded))
    return out
