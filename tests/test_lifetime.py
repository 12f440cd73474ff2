"""runtime.lifetime: stop signals recorded in a list, the parent watch, SIGTERM as Ctrl-C."""

import os
import signal
import threading

import pytest

from covtrack.runtime.lifetime import parent_gone, record_stop_signals, sigterm_as_interrupt


def test_stop_signals_are_recorded_then_the_old_handlers_come_back():
    before = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGINT)}
    flag, restore = record_stop_signals()
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        signal.getsignal(signal.SIGTERM)  # a bytecode boundary: the handlers have run
        assert flag == [signal.SIGTERM, signal.SIGINT]
    finally:
        restore()
    assert {sig: signal.getsignal(sig) for sig in before} == before


def test_off_the_main_thread_nothing_is_installed():
    before = signal.getsignal(signal.SIGTERM)
    out = {}
    thread = threading.Thread(target=lambda: out.setdefault("r", record_stop_signals()))
    thread.start()
    thread.join(timeout=5)
    flag, restore = out["r"]
    assert flag == [] and signal.getsignal(signal.SIGTERM) is before
    restore()
    assert signal.getsignal(signal.SIGTERM) is before


def test_parent_gone():
    assert parent_gone(None) is False  # not watched
    assert parent_gone(os.getppid()) is False
    assert parent_gone(os.getpid()) is True  # this process is not its own parent


def test_sigterm_raises_keyboard_interrupt():
    before = signal.getsignal(signal.SIGTERM)
    try:
        sigterm_as_interrupt()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            signal.getsignal(signal.SIGTERM)
    finally:
        signal.signal(signal.SIGTERM, before)
