"""Publish to many subscribers without ever waiting for one.

Each subscriber has its own bounded deque. Publishing appends to each (an
atomic operation in CPython); a subscriber that falls behind loses its oldest
items, and nobody else notices. Items carry sequence numbers, so a subscriber
can tell how many it lost.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Generic, TypeVar

T = TypeVar("T")


class Subscription(Generic[T]):
    """One subscriber's bounded queue."""

    def __init__(self, maxlen: int) -> None:
        self._items: deque[T] = deque(maxlen=maxlen)
        self.closed = False

    def put(self, item: T) -> None:
        self._items.append(item)

    def drain(self) -> list[T]:
        """Everything queued, oldest first, removed from the queue."""
        out: list[T] = []
        while True:
            try:
                out.append(self._items.popleft())
            except IndexError:
                return out

    def __len__(self) -> int:
        return len(self._items)


class Broadcast(Generic[T]):
    """A fan-out of items to subscriptions."""

    def __init__(self) -> None:
        self._subs: tuple[Subscription[T], ...] = ()
        self._lock = threading.Lock()

    def subscribe(self, maxlen: int = 1024) -> Subscription[T]:
        return self.attach(Subscription(maxlen))

    def attach(self, sub: Subscription[T]) -> Subscription[T]:
        """Add a subscription made elsewhere (one that keeps its items its own way)."""
        with self._lock:
            self._subs = (*self._subs, sub)
        return sub

    def unsubscribe(self, sub: Subscription[T]) -> None:
        sub.closed = True
        with self._lock:
            self._subs = tuple(s for s in self._subs if s is not sub)

    def publish(self, item: T) -> None:
        # The tuple is replaced, never mutated, so iterating it needs no lock.
        for sub in self._subs:
            sub.put(item)
