"""Driver selection and the interface's contract, whichever driver is behind it."""

from __future__ import annotations

import copy
import dataclasses
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hardware.clock import VirtualClock
from hardware.config import SimulatedGloveConfig, load_driver_config, make_driver
from hardware.driver import SupervisedCommand, claim_issuer
from hardware.drivers.simulated import SimulatedGlove
from hardware.errors import DeviceNotConnectedError, DriverConfigError
from pamcore.exceptions import ParameterError
from pamcore.parameters import N_FINGERS
from tests.hardware_helpers import supervised_command


@pytest.mark.parametrize(
    ("data", "says"),
    [
        ({"type": "bluetooth"}, "unknown driver 'bluetooth'; allowed: simulated, serial, nidaq"),
        ({"type": "serial"}, "driver serial: port: Field required"),
        ({"type": "serial", "port": "/dev/x", "baud": 9600}, "driver serial: baud:"),
        (
            {"type": "simulated", "faults": [{"kind": "gremlin", "start_s": 1}]},
            "driver simulated: faults.0.kind:",
        ),
        ({"type": "simulated", "speed": 0.5}, "driver simulated: speed: Input should be greater"),
        ({"type": "simulated", "speed": 50}, "driver simulated: speed: Input should be less"),
    ],
)
def test_bad_driver_configs_are_one_clear_line(data: dict[str, object], says: str) -> None:
    with pytest.raises(DriverConfigError) as err:
        load_driver_config(data)
    assert str(err.value).startswith(says)
    assert "\n" not in str(err.value)


def test_make_driver_builds_the_named_driver() -> None:
    glove = make_driver(load_driver_config({"type": "simulated", "seed": 3}))
    assert isinstance(glove, SimulatedGlove)


def test_a_driver_refuses_work_before_connect_and_vents_on_exit() -> None:
    clock = VirtualClock()
    glove = SimulatedGlove(SimulatedGloveConfig(), clock)
    with pytest.raises(DeviceNotConnectedError, match="connect"):
        glove.read_frame()
    with glove:
        glove.send(supervised_command(50.0))
        clock.advance(0.5)
        frame = glove.read_frame()
        assert frame.angles_rad.shape == (N_FINGERS,)
        assert frame.pressures_kpa.shape == (N_FINGERS, 2)
        assert np.all(frame.pressures_kpa[:, 0] > 20.0)
        assert frame.sequence == 1 and frame.healthy
    assert not glove.is_connected
    a, b = glove.commanded_kpa
    assert not a.any() and not b.any()
    glove.disconnect()  # twice is fine


def test_missing_plant_file_fails_at_connect(tmp_path: Path) -> None:
    glove = SimulatedGlove(SimulatedGloveConfig(plant=tmp_path / "nope.toml"))
    with pytest.raises(ParameterError, match="cannot read"):
        glove.connect()
    assert not glove.is_connected


def test_supervised_command_refuses_bad_pressures() -> None:
    # With the supervisor's own issuer, in a process of its own (it is claimed once).
    script = """
import numpy as np
from hardware.driver import claim_issuer
issue = claim_issuer()
for a in (np.full(5, np.nan), np.zeros(3), np.full(5, -1.0), np.full(5, np.inf)):
    try:
        issue(a, np.zeros(5))
    except ValueError as exc:
        assert "finite pressures" in str(exc), exc
    else:
        raise AssertionError(a)
print("refused")
"""
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=False
    )
    assert out.stdout == "refused\n", out.stderr


def test_only_the_supervisor_makes_commands() -> None:
    # hardware.safety is imported (tests.hardware_helpers): it has claimed the issuer.
    with pytest.raises(PermissionError, match="only from the safety supervisor"):
        SupervisedCommand(np.zeros(N_FINGERS), np.zeros(N_FINGERS), object())
    with pytest.raises(PermissionError, match="holds the only command issuer"):
        claim_issuer()
    assert not hasattr(SupervisedCommand, "issue")
    genuine = supervised_command(50.0)
    with pytest.raises(ValueError, match="InitVar"):
        dataclasses.replace(genuine, pressure_a_kpa=np.full(N_FINGERS, 500.0))  # type: ignore[call-arg]
    with pytest.raises(TypeError, match="not copied or pickled"):
        copy.copy(genuine)
    with pytest.raises(TypeError, match="not copied or pickled"):
        pickle.dumps(genuine)
    assert set(vars(genuine)) == {"pressure_a_kpa", "pressure_b_kpa"}  # the token is not kept


def test_an_issuer_claimed_before_the_supervisor_stops_it_loading() -> None:
    script = """
from hardware.driver import claim_issuer
claim_issuer()
try:
    import hardware.safety
except PermissionError as exc:
    print(exc)
"""
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=False
    )
    assert out.stdout == "the safety supervisor holds the only command issuer\n", out.stderr


COMPILED_AFTER_CONNECT = """
import numba
import pamcore.plant as plant
from hardware.config import SimulatedGloveConfig
from hardware.drivers.simulated import SimulatedGlove

def compiled():
    return {n: len(d.signatures) for n, d in vars(plant).items()
            if isinstance(d, numba.core.registry.CPUDispatcher)}

glove = SimulatedGlove(SimulatedGloveConfig())
glove.connect()
after_connect = compiled()
glove.read_frame()
print(after_connect == compiled(), sum(after_connect.values()))
"""


def test_the_simulated_glove_compiles_its_twin_at_connect_not_in_the_first_period() -> None:
    """The loop's first period read the twin first and compiled its kernels then: 4.4 s
    late on a fresh install's cold cache, 0.7 s even loading them from the cache. In an
    interpreter of its own (this one may have compiled them already): after ``connect``,
    the first read compiles nothing more."""
    done = subprocess.run(
        [sys.executable, "-c", COMPILED_AFTER_CONNECT],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    unchanged, kernels = done.stdout.split()
    assert unchanged == "True" and int(kernels) >= 2, done.stdout  # plant_step, _measure
