"""The one cache of rendered code and built libraries.

Where: ``$PNEUCASCADE_CACHE`` if set, else ``<temp dir>/pneucascade-cache-<uid>``
(:func:`cache_dir`). Everything in it is derived, keyed by content, and safe to delete at any
time (``rm -rf`` the folder; the next run rebuilds what it needs). Entries:

* ``src-<key>/NAME/``: a controller's rendered C sources (:func:`rendered_tree`), for a design
  that the committed generated/NAME does not hold (the co-simulation of an overridden config);
  ``key`` hashes every file name and text.
* ``lib-<key>/lib<stem>.so``: a shared library built by :mod:`codegen.build`
  (:func:`codegen.build.cached_shared_library`); ``key`` hashes the source names and bytes, the
  compiler's path and every flag (defines and precision included).

The key is the first 20 hex digits of a SHA-256. Entries appear atomically (written under a
temporary name, then renamed), so concurrent runs share them. What ``pneucascade generate``
writes (generated/NAME or ``--out``) is the product, not a cache: it is never written here.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

KEY_DIGITS = 20


def cache_dir() -> Path:
    """The cache folder (created if missing): ``$PNEUCASCADE_CACHE`` or ``<tmp>/pneucascade-cache-<uid>``."""
    base = os.environ.get("PNEUCASCADE_CACHE")
    path = Path(base) if base else Path(tempfile.gettempdir()) / f"pneucascade-cache-{os.getuid()}"
    path.mkdir(parents=True, exist_ok=True)
    return path


def content_key(parts: Iterable[tuple[str, bytes]], *extra: str) -> str:
    """The cache key of named byte strings (order-independent) and ``extra`` words (in order)."""
    h = hashlib.sha256()
    for name, data in sorted(parts):
        h.update(name.encode() + b"\0" + data + b"\0")
    for word in extra:
        h.update(word.encode() + b"\0")
    return h.hexdigest()[:KEY_DIGITS]


def rendered_tree(files: dict[str, str], name: str) -> Path:
    """``src-<key>/<name>``, holding ``files`` (file name -> text); written once, atomically (the
    files go into a temporary sibling that is renamed into place; a concurrent run that renamed
    first wins, with the same content)."""
    key = content_key((f, t.encode()) for f, t in files.items())
    out = cache_dir() / f"src-{key}" / name
    if out.is_dir():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.tmp-", dir=out.parent))
    try:
        for fname, text in files.items():
            (tmp / fname).write_text(text, encoding="utf-8", newline="\n")
        try:
            tmp.rename(out)
        except OSError:
            if not out.is_dir():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
