"""The link parameters every driver shares and the one retry policy every driver uses."""

import inspect

import pytest

from sensorbot.devices.aesop import AesopRobot
from sensorbot.devices.link import (
    DeviceDisconnected,
    DeviceError,
    DeviceTimeout,
    LinkSettings,
    ProtocolError,
    with_retries,
)
from sensorbot.devices.microscribe import MicroScribeArm
from sensorbot.devices.polaris import PolarisTracker
from sensorbot.devices.verax import VeraxSpectrometer
from sensorbot.registry import DEVICE, ConfigError, build

LINK_PARAMETERS = ["url", "timeout_s", "retries", "reconnect_attempts", "backoff_initial_s", "backoff_max_s"]


class FakeLink:
    """Counts what the policy does to the link."""

    def __init__(self) -> None:
        self.drained = 0
        self.reconnects = 0

    def drain(self) -> None:
        self.drained += 1

    def reconnect(self) -> None:
        self.reconnects += 1


def replies(*outcomes):
    """An exchange that raises or returns ``outcomes`` in turn."""
    pending = list(outcomes)

    def exchange():
        outcome = pending.pop(0)
        if isinstance(outcome, Exception):
            raise outcome
        return outcome

    return exchange


@pytest.mark.parametrize("driver", [PolarisTracker, MicroScribeArm, VeraxSpectrometer, AesopRobot])
def test_every_driver_takes_the_link_parameters_as_flat_keywords(driver):
    parameters = inspect.signature(driver.__init__).parameters
    assert [p for p in parameters if p in LINK_PARAMETERS] == LINK_PARAMETERS
    assert list(parameters)[1] == "url"
    device = build(DEVICE, {"name": driver.registered_name, "url": "loop://", "timeout_s": 0.2, "retries": 1})
    assert device.settings == LinkSettings(url="loop://", timeout_s=0.2, retries=1)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("timeout_s", 0.0),
        ("retries", -1),
        ("reconnect_attempts", -1),
        ("backoff_initial_s", -0.1),
        ("backoff_max_s", 0.01),
    ],
)
def test_unusable_link_settings_are_refused_naming_the_parameter(key, value):
    with pytest.raises(ValueError, match=rf"^{key}(: {value} is not a valid| must be >= backoff_initial_s)"):
        LinkSettings(**{key: value})
    # a bound is refused from the index before anything is built; the relation when the driver is built
    with pytest.raises(
        ConfigError,
        match=rf"device(\.{key}: {value} is not a valid .* for device component 'aesop'|"
        rf": device component 'aesop': {key} must be >= backoff_initial_s)",
    ):
        build(DEVICE, {"name": "aesop", key: value})


def test_damaged_replies_are_drained_and_resent_up_to_the_retries():
    link, seen = FakeLink(), []
    exchange = replies(ProtocolError("bad CRC"), DeviceTimeout("late"), "OKAY")
    assert with_retries(link, exchange, "PING", retries=2, on_retry=seen.append) == "OKAY"
    assert link.drained == 2 and [type(e) for e in seen] == [ProtocolError, DeviceTimeout]
    with pytest.raises(DeviceTimeout, match=r"PING: no valid reply after 2 tries \(late\)"):
        with_retries(FakeLink(), replies(ProtocolError("bad CRC"), DeviceTimeout("late")), "PING", retries=1)


def test_only_damage_and_what_the_driver_names_is_resent():
    class Refused(DeviceError):
        pass

    with pytest.raises(Refused):
        with_retries(FakeLink(), replies(Refused("no"), "OKAY"), "PING", retries=3)
    assert with_retries(FakeLink(), replies(Refused("no"), "OKAY"), "PING", 3, retryable=lambda e: True) == "OKAY"


def test_a_lost_port_is_reopened_once_restored_and_costs_no_retry():
    link, restored = FakeLink(), []
    exchange = replies(DeviceTimeout("late"), DeviceDisconnected("gone"), "OKAY")
    assert with_retries(link, exchange, "PING", retries=1, restore=lambda: restored.append(True)) == "OKAY"
    assert link.reconnects == 1 and restored == [True]
    with pytest.raises(DeviceDisconnected, match="again"):
        with_retries(FakeLink(), replies(DeviceDisconnected("gone"), DeviceDisconnected("again")), "PING", retries=3)
    link = FakeLink()
    with pytest.raises(DeviceDisconnected, match="gone"):
        with_retries(link, replies(DeviceDisconnected("gone"), "OKAY"), "PING", retries=3, reconnect=False)
    assert link.reconnects == 0


@pytest.mark.parametrize("operation", ["write", "read", "discard"])
def test_a_port_gone_at_the_tty_layer_is_a_disconnect_not_a_crash(operation, monkeypatch):
    import termios

    from sensorbot.devices.link import SerialLink

    link = SerialLink("loop://", timeout_s=0.05)
    link.open()

    def vanished(*args, **kwargs):
        raise termios.error(5, "Input/output error")

    port = link._port
    monkeypatch.setattr(port, {"write": "flush", "read": "read", "discard": "reset_input_buffer"}[operation], vanished)
    act = {
        "write": lambda: link.write(b"BX\r"),
        "read": lambda: link.read_until(b"\r"),
        "discard": link.discard_input,
    }[operation]
    with pytest.raises(DeviceDisconnected, match="Input/output error"):
        act()
    link.close()
