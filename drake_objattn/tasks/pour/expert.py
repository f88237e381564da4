"""The pour expert: the bottle moves above the target mug with its mouth over
the mug's opening, then tilts about the gripper's axis (wrist roll) to pour."""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from drake_objattn.tasks.planning import ExpertPlan, level_tool, solve_arm_ik, spline_through
from drake_objattn.timing import EPISODE_S
from drake_objattn.world.counterbalance import make_counterbalance_plant


@dataclasses.dataclass(frozen=True)
class PourStyle:
    """How the pour expert moves (all lengths in m, angles in rad, times in s).

    The mouth goes `approach_height` above the rim, `approach_lead` back from
    the mug's axis, upright; then through each of `mid_tilts` with the mouth
    `clearance + mid_raise` above the rim; then to `tilt` (about the
    gripper's x axis) with the mouth `clearance` above the rim and `lead`
    back from the axis, against the pour; it holds there to the end.
    """

    tilt: float
    clearance: float
    lead: float
    approach_height: float
    approach_lead: float
    mid_tilts: tuple
    times: tuple
    mid_raise: float = 0.03


#: The demonstrations of the attention issue (the shipped attention/*.pt
#: were trained on them): upright straight above the mug, tilt 2 rad. The
#: bottle's bottom reaches the rim there and can nudge the mug, and at 2 rad
#: the almonds mostly stay in the bottle (benchmarks/expert_pour.py); it
#: stays as it was so `scripts/reproduce_attention.sh` reproduces those files.
DEMO_POUR = PourStyle(tilt=2.0, clearance=0.07, lead=0.0, approach_height=0.07 + 0.05,
                      approach_lead=0.0, mid_tilts=(), times=(0.0, 2.0, 3.5, EPISODE_S))
#: The pour that empties the bottle (guided policy search's nominal): the
#: upright bottle's bottom clears the rim (it is 0.2 m tall); it tilts
#: through 1.3 and 2.1 rad with the mouth 15 cm over the rim, so neither the
#: lying bottle nor the fingers touch the mug, to pi (mouth straight down),
#: full at 3.6 s, with the mouth 6 cm over the rim. The end tilt was 3.0 rad
#: (8 degrees short of vertical) first, chosen with the inverse-dynamics
#: expert (`benchmarks/expert_pour.py --style all`, 12 held-out positions:
#: 7.83 in the mug, 0.17 spilled, 0 left). But the GPS local controllers,
#: which track less stiffly, left almonds lodged in the tilted bottle:
#: `benchmarks/local_controllers.py --json` (TVLQR on the nominal, full
#: world, the 8 training conditions) gave 6.88 / 0.12 / 1.0 at 3.0 rad,
#: 7.88 / 0.12 / 0 at pi, 7.5 / 0.5 / 0 at 3.2, 7.38 / 0.62 / 0 at 3.3 (the
#: bottle past vertical throws the almonds wide). Earlier figures: 2.6 rad
#: left 3.75 of 8 in the bottle; 2.9 and 3.0 without the steeper mid tilts
#: gave 7.5 and 7.58; reaching full tilt 0.6 s earlier spilled 0.8-0.9; 2 cm
#: more lead spilled 2.1. With the mouth 6 cm over the rim at a single mid
#: tilt, 0 of 8 succeeded: the bottle and the left finger pushed the mug 5 cm.
#: The clearance was 4 cm until the preset rims became the visual's rounded
#: lip: a stream 4 cm over the rim then hit the rim of the taller and the
#: farther mugs (the policy saw one rim height). With 6 cm (and the two mid
#: tilts) the policy pours tall_green 47/48 and short_red 47/48 at 48
#: held-out positions, against 45/48 and 46/48 at 4 cm.
GPS_POUR = PourStyle(tilt=float(np.pi), clearance=0.06, lead=0.01, approach_height=0.23,
                     approach_lead=0.06, mid_tilts=(1.3, 2.1), mid_raise=0.11,
                     times=(0.0, 1.8, 2.4, 3.0, 3.6, EPISODE_S))
#: The nominal the policies of the attention-issue era were trained on
#: (2.6 rad end tilt, mid tilts 1.2 and 1.9): about 4 of 8 almonds reach the
#: mug, the rest stay in the bottle. Kept for the style study.
GPS_POUR_2_6 = dataclasses.replace(GPS_POUR, tilt=2.6, mid_tilts=(1.2, 1.9))


def pour_mouth_target(mug_X_WO: RigidTransform, mug_height: float, *, tilt: float,
                      clearance: float, lead: float):
    """(p_W (3,), R_WT): where the bottle mouth and the tool go to pour.

    The mouth sits ``clearance`` above the mug's rim, ``lead`` back from the
    mug's axis against the direction the tilted mouth points, so that the
    almonds leaving it with a sideways speed land in the middle of the mug.
    """
    R_tilt = level_tool() @ RotationMatrix(RollPitchYaw(-tilt, 0.0, 0.0))
    axis = R_tilt.matrix()[:, 2]
    sideways = np.array([axis[0], axis[1], 0.0])
    sideways /= max(np.linalg.norm(sideways), 1e-9)
    rim = mug_X_WO.translation() + [0.0, 0.0, mug_height]
    return rim + [0.0, 0.0, clearance] - lead * sideways, R_tilt


def plan_pour(scenario, mug_X_WO: RigidTransform, mug_height: float, q0,
              style: PourStyle = DEMO_POUR) -> ExpertPlan:
    """Keyframes of `style` (see PourStyle), joined by a cubic spline."""
    plant, _ = make_counterbalance_plant(scenario, payload=False)
    mouth = plant.GetFrameByName("bottle_mouth")
    above = pour_mouth_target(mug_X_WO, mug_height, tilt=0.0, clearance=style.approach_height,
                              lead=style.approach_lead)[0]
    q_above = solve_arm_ik(plant, mouth, above, level_tool(), q0, what="pour approach")
    knots = [q0, q_above]
    for mid_tilt in style.mid_tilts:
        knots.append(solve_arm_ik(plant, mouth, *pour_mouth_target(
            mug_X_WO, mug_height, tilt=mid_tilt, clearance=style.clearance + style.mid_raise,
            lead=style.lead), knots[-1], rot_tol=0.05, what="pour mid tilt"))
    # Tilting about the tool's x axis swings the mouth sideways: solve the
    # tilted pose for the mouth over the rim directly.
    p_pour, R_tilt = pour_mouth_target(mug_X_WO, mug_height, tilt=style.tilt,
                                       clearance=style.clearance, lead=style.lead)
    q_pour = solve_arm_ik(plant, mouth, p_pour, R_tilt, knots[-1], rot_tol=0.05,
                          what="pour tilt")
    knots += [q_pour, q_pour]
    times = np.array(style.times)
    if len(times) != len(knots):
        raise ValueError(f"pour style has {len(times)} times for {len(knots)} keyframes")
    knots = np.array(knots)
    return ExpertPlan(times, knots, spline_through(times, knots),
                      {"mouth_above": above, "mouth_pour": p_pour})
