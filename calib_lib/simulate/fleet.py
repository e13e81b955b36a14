"""A simulated fleet: K varied robots, one dataset each, for trying batch runs.

``simulate_fleet(n, seed, out)`` writes ``out/fleet-<seed>-<k>/`` (the
datasets) and ``out/fleet-<seed>-<k>.truth.yaml`` (their truth) for k = 0 ..
n-1. Each robot differs from the others in what differs across a real line of
robots and the measurement sessions of a week:

- its own geometric errors (``geometry="random"``: a real UR5's error sizes,
  drawn from the robot's own seed), waypoints and tracker set-up;
- its tracker clock: offset 0.5-8 s of either sign and a drift of -30..30 ppm;
- its tracker noise: ``mpe`` (the AT960's maximum permissible error) for about
  one robot in three, ``typical`` for the others;
- its repeatability: 6-20 um (1 sigma per axis and visit).

Everything follows from ``seed``: the same seed writes the same bytes. On the
command line: ``calib simulate-fleet --n K --seed S --out DIR``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calib_lib.simulate.recording import simulate
from calib_lib.simulate.writer import check_outputs, write_recording

FLEET_SCENARIOS = ("quick", "paper")


@dataclass(frozen=True)
class FleetMember:
    """One robot of a fleet: its dataset name, seed and the settings that vary."""

    name: str
    seed: int
    offset_s: float
    drift_ppm: float
    noise: str
    repeatability: float  # m

    def overrides(self) -> dict:
        """The ``simulate`` overrides of this robot."""
        return {
            "geometry": "random",
            "offset_s": self.offset_s,
            "drift_ppm": self.drift_ppm,
            "noise": self.noise,
            "repeatability": self.repeatability,
        }


def fleet_members(n: int, seed: int = 0) -> list[FleetMember]:
    """The n robots of fleet ``seed`` (names ``fleet-<seed>-<k>``), without simulating them."""
    if n < 1:
        raise ValueError(f"a fleet needs at least one robot (n={n})")
    width = len(str(n - 1))
    members = []
    for k, child in enumerate(np.random.SeedSequence(int(seed)).spawn(n)):
        rng = np.random.default_rng(child)
        members.append(
            FleetMember(
                name=f"fleet-{seed}-{k:0{width}d}",
                seed=int(child.generate_state(1)[0]),
                offset_s=round(float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 8.0)), 4),
                drift_ppm=round(float(rng.uniform(-30.0, 30.0)), 2),
                noise="mpe" if rng.uniform() < 1 / 3 else "typical",
                repeatability=round(float(rng.uniform(6e-6, 20e-6)), 8),
            )
        )
    return members


def simulate_fleet(
    n: int, seed: int = 0, out="data/raw", scenario: str = "quick", overwrite: bool = False
) -> list[Path]:
    """Simulate and write n varied robots into ``out``; returns their dataset folders.

    Args:
        n: number of robots.
        seed: seed of the fleet; robot k gets its own seed from it.
        out: output folder: ``out/<name>/`` and ``out/<name>.truth.yaml`` per robot.
        scenario: ``quick`` (75 s, 10 waypoints: fast) or ``paper`` (600 s, 38 waypoints).
        overwrite: replace existing datasets of the same names (else FileExistsError,
            raised before anything is written).
    """
    if scenario not in FLEET_SCENARIOS:
        raise ValueError(f"scenario {scenario!r}: choose one of {', '.join(FLEET_SCENARIOS)}")
    members = fleet_members(n, seed)
    out = Path(out)
    for member in members:  # every member checked before any is written
        check_outputs(out / member.name, overwrite)
    return [
        write_recording(
            simulate(scenario, member.seed, name=member.name, **member.overrides()),
            out,
            overwrite=overwrite,
        )
        for member in members
    ]
