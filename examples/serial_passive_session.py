"""A passive session on a serial glove, end to end.

Start the firmware emulator in one terminal (or plug in a glove)::

    .venv/bin/pamdash glove emulate
    emulating glove on /dev/pts/3

then run, in another::

    .venv/bin/python examples/serial_passive_session.py --port /dev/pts/3 --duration 30

It connects, runs passive flexion/extension (1.2 rad peak, 25 s cycle by default) with
the product's controller (pamdash's, ``--controller default``) through the safety
supervisor, prints each finger's tracking error and the safety events, and vents the
glove at the end, or at once on Ctrl-C.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hardware.config import SerialGloveConfig, make_driver
from hardware.errors import HardwareError
from hardware.loop import ControlLoop
from hardware.safety import SafetySupervisor
from pamcore.controllers import ControllerSetup, make_controller
from pamcore.parameters import FINGERS, N_FINGERS
from pamcore.plant import pam_model
from pamcore.plant_config import PlantConfig
from pamcore.tracking import desired_samples
from pamcore.trajectories import PassiveTrajectory


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", required=True, help="serial device, e.g. /dev/ttyACM0")
    parser.add_argument("--duration", type=float, default=30.0, help="seconds")
    parser.add_argument("--peak", type=float, default=1.2, help="peak flexion, rad")
    parser.add_argument("--cycle", type=float, default=25.0, help="cycle period, s")
    # rbfnno-ff rings in chamber A on the re-identified twin and the supervisor vents it.
    parser.add_argument("--controller", default="default")
    args = parser.parse_args()

    trajectory = PassiveTrajectory(np.full(N_FINGERS, args.peak), args.cycle)
    setup = ControllerSetup(pam_model(PlantConfig.paper_twin()), desired_samples(trajectory, 0.01))
    try:
        glove = make_driver(SerialGloveConfig(port=args.port))
        glove.connect()
    except HardwareError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    supervisor = SafetySupervisor(glove)
    loop = ControlLoop(glove, make_controller(args.controller, setup), trajectory, supervisor)
    samples = loop.samples.subscribe(maxlen=int(args.duration * 100) + 1000)
    try:
        loop.start()
        time.sleep(args.duration)  # the loop runs in its own thread meanwhile
    except KeyboardInterrupt:
        supervisor.emergency_stop("Ctrl-C")
    finally:
        loop.stop()
        glove.disconnect()
    got = samples.drain()
    errors = np.array([s.error_rad for s in got if s.safety_state == "ok"])
    print(f"{len(got)} periods, safety {supervisor.state}; timing {loop.timing()}")
    if errors.size:
        for i, name in enumerate(FINGERS):
            print(f"{name:<7} mean |error| {np.nanmean(np.abs(errors[:, i])):.4f} rad")
    for event in supervisor.history:
        print(f"safety event: {event.alarm.value} ({event.priority.value}): {event.message}")
    return 0 if not supervisor.faulted else 1


if __name__ == "__main__":
    sys.exit(main())
