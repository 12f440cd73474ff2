"""The opt-in low-latency mode (PM QoS CPU latency request): held for a run, released after."""

import json
import os
import struct
from pathlib import Path

import pytest

from covtrack.runtime import lowlatency
from covtrack.runtime.lowlatency import (
    LowLatencyUnavailable,
    cpu_latency_request,
    current_bound_us,
    unavailable_reason,
)
from covtrack.supervisor.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_disabled_touches_nothing(tmp_path):
    with cpu_latency_request(False, device=str(tmp_path / "absent")) as held:
        assert held is False


def test_missing_device_is_a_clear_error(tmp_path):
    dev = tmp_path / "no-such-device"
    with pytest.raises(LowLatencyUnavailable, match=f"cannot open {dev}: No such file"):
        with cpu_latency_request(device=str(dev)):
            pytest.fail("the block must not run")


def test_request_is_written_and_the_file_closed(tmp_path):
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    fds_before = set(os.listdir("/proc/self/fd"))
    with cpu_latency_request(max_latency_us=7, device=str(dev)) as held:
        assert held is True
        assert struct.unpack("=i", dev.read_bytes()) == (7,)
    assert set(os.listdir("/proc/self/fd")) == fds_before  # released


def test_bad_bound_or_mode_is_rejected(tmp_path):
    for bad in (-1, 1.5, True):
        with pytest.raises(ValueError, match="max_latency_us"):
            with cpu_latency_request(max_latency_us=bad, device=str(tmp_path / "d")):
                pass
    for bad in (1, "on", None):
        with pytest.raises(ValueError, match="low-latency mode"):
            with cpu_latency_request(bad, device=str(tmp_path / "d")):
                pass


def test_auto_goes_without_when_unavailable_and_holds_when_possible(tmp_path):
    with cpu_latency_request("auto", device=str(tmp_path / "absent")) as held:
        assert held is False
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    with cpu_latency_request("auto", device=str(dev)) as held:
        assert held is True and struct.unpack("=i", dev.read_bytes()) == (0,)


def test_an_error_inside_the_block_is_not_swallowed_and_the_request_is_released(tmp_path):
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    fds_before = set(os.listdir("/proc/self/fd"))
    for mode in (True, "auto"):
        with pytest.raises(KeyError):
            with cpu_latency_request(mode, device=str(dev)):
                raise KeyError("boom")
    assert set(os.listdir("/proc/self/fd")) == fds_before


def test_run_without_access_fails_before_writing_anything(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(lowlatency, "DEVICE", str(tmp_path / "no-pm-qos"))
    out = tmp_path / "runs"
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--low-latency", "--out", str(out),
                 "--no-progress", "--rerun", "off"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "--low-latency: cannot open" in err and "no-pm-qos" in err
    assert not out.exists()


def test_default_run_goes_without_when_unavailable(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(lowlatency, "DEVICE", str(tmp_path / "no-pm-qos"))
    out = tmp_path / "runs"
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=3", "--out",
                 str(out), "--run-id", "r", "--no-progress", "--rerun", "off"])
    assert code == 0, capsys.readouterr().err
    assert json.loads((out / "r" / "summary.json").read_text())["low_latency"] is False


@pytest.mark.skipif(unavailable_reason() is not None, reason=str(unavailable_reason()))
def test_real_device_bound_is_zero_while_held_and_restored_after():
    before = current_bound_us()
    with cpu_latency_request():
        assert current_bound_us() == 0
    assert current_bound_us() == before


@pytest.mark.skipif(unavailable_reason() is not None, reason=str(unavailable_reason()))
def test_the_default_is_off_and_the_flag_holds_the_request_and_says_so(tmp_path, capsys):
    out = tmp_path / "runs"
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=3", "--out",
                 str(out), "--run-id", "r", "--no-progress", "--rerun", "off"])
    assert code == 0
    assert "low latency" not in capsys.readouterr().err
    assert json.loads((out / "r" / "summary.json").read_text())["low_latency"] is False
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=3", "--out",
                 str(out), "--run-id", "on", "--no-progress", "--rerun", "off",
                 "--low-latency"])
    assert code == 0
    said = [x for x in capsys.readouterr().err.splitlines() if "low latency" in x]
    assert len(said) == 1 and "holding a PM QoS request" in said[0]
    assert json.loads((out / "on" / "summary.json").read_text())["low_latency"] is True


def test_the_default_is_off_even_where_the_request_could_be_held(tmp_path, monkeypatch, capsys):
    """A device anyone may open: the default run still does not touch it (opt-in)."""
    dev = tmp_path / "dev"
    dev.write_bytes(b"")
    monkeypatch.setattr(lowlatency, "DEVICE", str(dev))
    out = tmp_path / "runs"
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=2", "--out",
                 str(out), "--run-id", "r", "--no-progress", "--rerun", "off"])
    assert code == 0, capsys.readouterr().err
    assert dev.read_bytes() == b""  # never written: no request was made
    assert json.loads((out / "r" / "summary.json").read_text())["low_latency"] is False
    code = main(["run", str(ROOT / "scenarios/base.toml"), "--set", "run.steps=2", "--out",
                 str(out), "--run-id", "on", "--no-progress", "--rerun", "off", "--low-latency"])
    assert code == 0
    said = [x for x in capsys.readouterr().err.splitlines() if "low latency" in x]
    assert said == [f"covtrack: low latency: holding a PM QoS request ({dev} = 0: idle CPUs poll "
                    "instead of sleeping, machine-wide) while the run lasts"]
    assert struct.unpack("=i", dev.read_bytes()[-4:]) == (0,)
    assert json.loads((out / "on" / "summary.json").read_text())["low_latency"] is True
