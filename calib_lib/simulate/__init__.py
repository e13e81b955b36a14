"""The virtual robot, its program and the laser tracker (issue 3).

``simulate(scenario, seed, **overrides)`` returns a Recording (joint and
tracker streams as arrays in SI units, with their truth);
``write_recording(recording, out_dir, joints_format, tracker_format)`` writes
it as a dataset folder ``out_dir/<name>/`` that ``calib_lib.io.load_dataset``
reads, and ``out_dir/<name>.truth.yaml`` beside it (``calib_lib.io.truth``
reads it). The same seed gives the same bytes. On the command line:
``calib simulate --scenario paper --seed 0 --out DIR``.

Modules: ``program`` (waypoints and trapezoidal linear moves), ``truth``
(true geometry, compliance, thermal growth), ``streams`` (sampling, clocks,
noise, beam breaks, outliers), ``scenarios`` (settings), ``recording``
(the simulation), ``writer`` (files).

Example::

    from calib_lib.simulate import simulate, write_recording
    rec = simulate("paper", seed=0)
    rec.static_count()            # samples with true tool speed < 2 mm/s
    folder = write_recording(rec, "/tmp/sim", joints_format="rosbag1")
"""

from calib_lib.simulate.fleet import FleetMember, fleet_members, simulate_fleet
from calib_lib.simulate.recording import STATIC_SPEED, Recording, simulate, static_mask
from calib_lib.simulate.scenarios import SCENARIOS, SimConfig, scenario_config, scenario_names
from calib_lib.simulate.writer import (
    JOINT_FILES,
    TRACKER_FILES,
    truth_dict,
    write_recording,
)

__all__ = [
    "FleetMember",
    "JOINT_FILES",
    "SCENARIOS",
    "STATIC_SPEED",
    "TRACKER_FILES",
    "Recording",
    "SimConfig",
    "fleet_members",
    "scenario_config",
    "scenario_names",
    "simulate",
    "simulate_fleet",
    "static_mask",
    "truth_dict",
    "write_recording",
]
