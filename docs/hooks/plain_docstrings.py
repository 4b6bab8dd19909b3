"""
griffe extension for the API pages: the package's docstrings are plain text, not Markdown.

They write mathematics such as ``[[G, A^T], [A, 0]] [x; lam]`` or ``psi_t * G_t``, which
Markdown would turn into reference links or emphasis. Outside code spans (text in
backticks, which stays code) every backslash, ``[``, ``]``, ``*`` and ``_`` is escaped, so each
docstring renders as written.
"""

import re

from griffe import Extension

_CODE = re.compile(r'(`+)(?:.+?)\1', re.DOTALL)
_SPECIAL = re.compile(r'([\\\[\]*_])')


def plain(text):
    """Return `text` with the Markdown specials escaped outside its code spans."""
    out, last = [], 0
    for span in _CODE.finditer(text):
        out.append(_SPECIAL.sub(r'\\\1', text[last:span.start()]))
        out.append(span.group(0))
        last = span.end()
    out.append(_SPECIAL.sub(r'\\\1', text[last:]))
    return ''.join(out)


class PlainDocstrings(Extension):
    """Escape the Markdown specials of every docstring as griffe loads it."""

    def on_instance(self, *, obj, **kwargs):
        """Rewrite the docstring of `obj`, if it has one."""
        if obj.docstring is not None:
            obj.docstring.value = plain(obj.docstring.value)
