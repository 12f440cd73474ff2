"""interrupts_deferred: a signal that lands while a step is written takes effect after it."""

from __future__ import annotations

import signal
import threading
import time

import pytest

from covtrack.supervisor.output.interrupts import interrupts_deferred


class OtherThread:
    """A thread started before the block (as Zenoh's are: a thread started inside would inherit
    the block's signal mask); ``send`` directs a signal at it, as the kernel may pick any
    thread of the process for a process-wide signal."""

    def __enter__(self):
        self.stop = threading.Event()
        self.t = threading.Thread(target=self.stop.wait, daemon=True)
        self.t.start()
        return self

    def send(self, sig: int) -> None:
        signal.pthread_kill(self.t.ident, sig)
        time.sleep(0.05)  # its C handler ran there; Python's own handler runs in the main thread

    def __exit__(self, *exc):
        self.stop.set()
        self.t.join()


@pytest.fixture
def sigint_default():
    """SIGINT as an interactive Python has it (a suite started in the background ignores it)."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_a_sigint_to_another_thread_waits_for_the_end_of_the_block(sigint_default):
    done = []
    with OtherThread() as other, pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            other.send(signal.SIGINT)
            for _ in range(1000):  # bytecodes run: Python had every chance to run a handler
                pass
            done.append("written")
    assert done == ["written"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_sigterm_goes_to_the_handler_that_was_in_place(monkeypatch):
    got = []
    old = signal.signal(signal.SIGTERM, lambda signum, _frame: got.append(signum))
    try:
        with OtherThread() as other:
            with interrupts_deferred():
                other.send(signal.SIGTERM)
                assert got == []
            assert got == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, old)


def test_an_ignored_sigint_stays_ignored():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with OtherThread() as other:
            with interrupts_deferred():
                other.send(signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)


def test_nothing_is_delivered_without_a_signal(sigint_default):
    with interrupts_deferred():
        pass
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
