"""Small caches keyed by the identity of an immutable object (a Model, a ModelSpec).

A Model and its validated ModelSpec never change after construction, so what is
derived from one (its plain data, its resolved structure, its touchdown state, its
compiled arrays) can be reused while the same object is asked again.  Each entry
holds its object, so the object's ``id`` cannot be reused while the entry lives.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")


class IdentityMemo:
    """The last ``size`` values of ``compute()`` per ``(obj, key)``, by ``obj``'s identity."""

    def __init__(self, size: int):
        self.size = size
        self._entries: OrderedDict[tuple[int, Hashable], tuple[Any, Any]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, obj: Any, key: Hashable, compute: Callable[[], T]) -> T:
        k = (id(obj), key)
        with self._lock:
            hit = self._entries.get(k)
            if hit is not None and hit[0] is obj:
                self._entries.move_to_end(k)
                return hit[1]
        value = compute()  # outside the lock: it may raise, or use another memo
        with self._lock:
            self._entries[k] = (obj, value)
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)
        return value

    def peek(self, obj: Any, key: Hashable) -> Any:
        """The value held for ``(obj, key)``, or None (nothing is computed)."""
        with self._lock:
            hit = self._entries.get((id(obj), key))
            return hit[1] if hit is not None and hit[0] is obj else None

    def put(self, obj: Any, key: Hashable, value: Any) -> None:
        """Store ``value`` for ``(obj, key)``, as if ``compute()`` had returned it."""
        with self._lock:
            self._entries[(id(obj), key)] = (obj, value)
            self._entries.move_to_end((id(obj), key))
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)

    def clear(self) -> None:
        with self._lock:
            self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)
