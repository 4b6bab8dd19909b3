"""
The grammar of the pnac_ros tags, checked before anything costly is done with a message.

A tag is ``<kind> key=value ... [mac=HEX]``: ASCII only, at most ``MAX_LABEL`` characters,
a kind and keys of lower-case letters, digits and ``_``, integer values of ASCII digits
(an optional ``-``), and the authentication code, when there is one, last and exactly 64
lower-case hex digits. ``well_formed`` says whether a label keeps to it;
``parse_label`` reads the fields of any label without raising (words that are not
``key=integer`` are skipped, a label that is not ASCII or is too long has no fields), so a
stranger's tag cannot make a reader raise (``int('²')`` would: ``'²'.isdigit()`` is True).

ROS-free: used by the wire contract, the nodes and the bag checks.
"""

from __future__ import annotations

import re

__all__ = ['MAX_LABEL', 'code_well_formed', 'parse_label', 'seq_of', 'usable', 'well_formed']

MAX_LABEL = 512
_KIND = re.compile(r'[a-z][a-z0-9_]{0,31}', re.ASCII)
_FIELD = re.compile(r'([a-z][a-z0-9_]{0,31})=(-?[0-9]{1,20})', re.ASCII)
_CODE = re.compile(r'[0-9a-f]{64}', re.ASCII)


def usable(label: object) -> bool:
    """Return True for a tag a reader may take in at all: a str, ASCII, <= MAX_LABEL."""
    return isinstance(label, str) and len(label) <= MAX_LABEL and label.isascii()


def code_well_formed(code: object) -> bool:
    """Return True if `code` is 64 lower-case hex digits (the form of an HMAC-SHA256)."""
    return isinstance(code, str) and _CODE.fullmatch(code) is not None


def well_formed(label: object) -> bool:
    """Return True if `label` keeps to the tag grammar (module docstring)."""
    if not usable(label):
        return False
    words = str(label).split(' ')
    if words[-1].startswith('mac='):
        if not code_well_formed(words.pop()[4:]):
            return False
    if not words or _KIND.fullmatch(words[0]) is None:
        return False
    keys = []
    for word in words[1:]:
        match = _FIELD.fullmatch(word)
        if match is None:
            return False
        keys.append(match.group(1))
    return len(keys) == len(set(keys))


def parse_label(label: str) -> tuple[str, dict[str, int]]:
    """Return (kind, {key: int}) of a tag string, e.g. ('gains', {'episode': 3})."""
    if not usable(label):
        return '', {}
    words = label.split()
    fields = {}
    for word in words[1:]:
        match = _FIELD.fullmatch(word)
        if match is not None:
            fields[match.group(1)] = int(match.group(2))
    return (words[0] if words else ''), fields


def seq_of(label: str) -> int:
    """Return the ``seq=`` field of a tag (0 without one, or when the tag is unusable)."""
    return parse_label(label)[1].get('seq', 0)
