"""Figures about the PR2 model that `objattn robot-info --json` prints."""

from __future__ import annotations

import numpy as np

from drake_objattn.world.pr2 import TOOL_FRAME


def _pose_dict(X) -> dict:
    return {
        "xyz": [round(float(v), 6) for v in X.translation()],
        "rpy": [round(float(v), 6) for v in X.rotation().ToRollPitchYaw().vector()],
    }


def robot_info(scenario) -> dict:
    """Actuated joints (chain order, limits), the tool frame at q = 0 in
    torso_lift_link, and the head camera's pose in the world and intrinsics."""
    from drake_objattn.diagram import MakeObjAttnDiagram

    station = MakeObjAttnDiagram(scenario)
    plant, pr2 = station.plant, station.world.pr2
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, pr2.arm_instance, np.zeros(7))
    X_TorsoTool = plant.CalcRelativeTransform(context, pr2.frame("torso_lift_link"),
                                              pr2.frame(TOOL_FRAME))
    info = station.camera_info
    joints = []
    for i, name in enumerate(pr2.arm_joint_names):
        lower, upper = pr2.position_lower[i], pr2.position_upper[i]
        joints.append({
            "name": name,
            "effort_limit": float(pr2.effort_limits[i]),
            "lower": None if np.isinf(lower) else float(lower),
            "upper": None if np.isinf(upper) else float(upper),
        })
    return {
        "actuated_joints": joints,
        "tool_frame_in_torso_at_q0": _pose_dict(X_TorsoTool),
        "counterbalance": scenario.pr2.counterbalance,
        "head_camera": {
            "frame": scenario.camera.frame,
            "X_WC": _pose_dict(station.X_WC),
            "width": info.width(),
            "height": info.height(),
            "fx": info.focal_x(),
            "fy": info.focal_y(),
            "cx": info.center_x(),
            "cy": info.center_y(),
            "horizontal_fov_deg": float(np.rad2deg(info.fov_x())),
            "vertical_fov_deg": float(np.rad2deg(info.fov_y())),
        },
    }
