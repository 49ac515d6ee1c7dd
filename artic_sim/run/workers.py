"""One object in a background worker, by the standard library (``concurrent.futures``).

``Worker(kind, factory, *args)`` makes ``factory(*args)`` in a worker and returns at once;
``submit("method", *args)`` queues a call of that object's method and returns a ``Future``;
the calls run one after another, in the order submitted. The kinds:

    "thread"  a ``ThreadPoolExecutor`` of one thread: the object lives in this process.
    "fork"    a ``ProcessPoolExecutor`` of one process started by ``fork``: the factory's
              arguments are inherited (not pickled), the calls' arguments and results are
              pickled; the object lives in the child, which ignores Ctrl-C (the parent
              handles it and stops the worker).
    "serial"  no worker: each call runs here when it is submitted (a finished Future).

Which kind each of the run's workers uses, and why, is in docs/performance.md
("Concurrency"); ``DEFAULT_KINDS`` holds those choices.
"""

from __future__ import annotations

import itertools
from collections import deque
from concurrent.futures import Future
from typing import Optional

KINDS = ("serial", "thread", "fork")
# the measured choices (docs/performance.md, "Concurrency"): the simulation beside the fit,
# the video's set-up and rendering, and the second rendering worker
# and the two workers sharing a long input's blocks of features and inversion
DEFAULT_KINDS = {"simulation": "thread", "video": "fork", "render helper": "fork",
                 "inversion": "fork"}

_COUNT = itertools.count()
_ARGS: dict = {}  # token -> (factory, args), set in the worker by its initializer
_OBJECTS: dict = {}  # token -> the object its worker made


def can_fork() -> bool:
    """Whether this platform starts processes by ``fork`` (Linux; not Windows, and not
    macOS's default)."""
    import multiprocessing as mp

    return "fork" in mp.get_all_start_methods()


def kind_for(use: str, kind: Optional[str] = None, fork_safe: bool = True) -> str:
    """The kind of worker for ``use`` (a key of ``DEFAULT_KINDS``): ``kind`` when given, else
    the default; "fork" becomes "thread" where it is unavailable or unsafe: ``fork_safe``
    False (e.g. a GL context exists in this process), or called from a thread other than
    the main one (a worker thread: the child would inherit locks held by other threads)."""
    import threading

    kind = DEFAULT_KINDS[use] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"worker kind must be one of {', '.join(KINDS)}, got {kind!r}")
    in_main = threading.current_thread() is threading.main_thread()
    if kind == "fork" and not (fork_safe and in_main and can_fork()):
        return "thread"
    return kind


def one_line(exc: BaseException) -> str:
    """``Class: first line of the message`` of an error raised in (or by) a worker."""
    text = str(exc).strip().splitlines()
    return exc.__class__.__name__ + (f": {text[0]}" if text else "")


def _stash(token: str, factory, args: tuple, ignore_sigint: bool) -> None:
    """The worker's initializer (it cannot fail: the factory runs as the first call)."""
    if ignore_sigint:
        import signal

        signal.signal(signal.SIGINT, signal.SIG_IGN)
    _ARGS[token] = (factory, args)


class _Unmade:
    """In place of an object whose factory raised: every call raises that error again."""

    def __init__(self, error: BaseException):
        self.error = error


def _make(token: str) -> None:
    factory, args = _ARGS.pop(token)
    try:
        _OBJECTS[token] = factory(*args)
    except BaseException as exc:
        _OBJECTS[token] = _Unmade(exc)
        raise


def _call(token: str, method: str, args: tuple):
    obj = _OBJECTS[token]
    if isinstance(obj, _Unmade):
        raise obj.error
    return getattr(obj, method)(*args)


def _drop(token: str) -> None:
    _OBJECTS.pop(token, None)


class Worker:
    """``factory(*args)`` made and called in a worker of ``kind`` (see the module)."""

    def __init__(self, kind: str, factory, *args, name: str = "artic-worker"):
        if kind not in KINDS:
            raise ValueError(f"worker kind must be one of {', '.join(KINDS)}, got {kind!r}")
        self.kind = kind
        self._token = f"{name}-{next(_COUNT)}"
        init = (self._token, factory, args, kind == "fork")
        self._executor = None
        if kind == "thread":
            from concurrent.futures import ThreadPoolExecutor

            self._executor = ThreadPoolExecutor(1, name, initializer=_stash, initargs=init)
        elif kind == "fork":
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._executor = ProcessPoolExecutor(1, mp.get_context("fork"), initializer=_stash,
                                                 initargs=init)
        else:
            _stash(*init[:3], False)
        self._pending: deque = deque()  # submitted calls, perhaps not finished
        self._closed = False
        self.made = self._submit(_make, self._token)  # the fork happens here

    def _submit(self, fn, *args) -> Future:
        if self._executor is not None:
            future = self._executor.submit(fn, *args)
            while self._pending and self._pending[0].done():  # they finish in order
                self._pending.popleft()
            self._pending.append(future)
            return future
        future = Future()
        try:
            future.set_result(fn(*args))
        except Exception as exc:  # raised by result(), as a worker's error is
            future.set_exception(exc)
        return future

    def submit(self, method: str, *args) -> Future:
        """Queue ``obj.method(*args)``; its Future gives the result (or raises its error)."""
        if self._closed:
            raise RuntimeError(f"{self._token}: the worker is closed")
        return self._submit(_call, self._token, method, args)

    def call(self, method: str, *args):
        """``obj.method(*args)``, waited for."""
        return self.submit(method, *args).result()

    def close(self, method: Optional[str] = None, *args) -> None:
        """Drop the calls not started yet, run ``obj.method(*args)`` if given (the clean-up;
        its error ignored), and wait for the worker to end. Closing twice does nothing."""
        if self._closed:
            return
        for future in self._pending:
            future.cancel()
        try:
            if method is not None:
                self.submit(method, *args).exception()
            self._submit(_drop, self._token)
        except Exception:  # a broken worker (its process died): nothing to clean up
            pass
        finally:
            self._closed = True
            if self._executor is not None:
                self._executor.shutdown(wait=True)
            _ARGS.pop(self._token, None)
