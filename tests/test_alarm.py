"""The Bus's alarm thread: wakes a blocked loop at its deadline, never when it is not blocked."""

import threading
import time

from covtrack.runtime.alarm import Alarm

WAIT_S = 5.0  # generous: only liveness is checked, never speed


def make():
    fired = threading.Event()
    return Alarm(fired.set), fired


def test_wakes_a_blocked_loop_after_its_deadline():
    alarm, fired = make()
    try:
        t0 = time.monotonic()
        alarm.arm(t0 + 0.05)
        assert fired.wait(WAIT_S)
        assert time.monotonic() >= t0 + 0.05
    finally:
        alarm.stop()


def test_no_wake_once_disarmed():
    alarm, fired = make()
    try:
        alarm.arm(time.monotonic() + 2.0)  # disarmed long before the deadline, even on a slow CI
        alarm.disarm()
        assert not fired.wait(2.5)
    finally:
        alarm.stop()


def test_a_nearer_deadline_interrupts_a_far_one():
    alarm, fired = make()
    try:
        alarm.arm(time.monotonic() + 60)
        time.sleep(0.05)  # the thread now sleeps towards the far deadline
        alarm.arm(time.monotonic() + 0.05)
        assert fired.wait(WAIT_S)
    finally:
        alarm.stop()


def test_fires_once_per_arming():
    count = []
    fired = threading.Event()

    def wake():
        count.append(1)
        fired.set()

    alarm = Alarm(wake)
    try:
        for n in (1, 2):
            fired.clear()
            alarm.arm(time.monotonic() + 0.02)
            assert fired.wait(WAIT_S)
            time.sleep(0.2)  # a second wake for the same arming would come now
            assert len(count) == n
    finally:
        alarm.stop()


def test_stop_ends_the_thread():
    alarm, _ = make()
    alarm.arm(time.monotonic() + 60)
    alarm.stop()
    assert not alarm._thread.is_alive()
