"""The default layout shipped inside every recording.

Left: the robot walking in 3D (estimate solid, truth as a green wireframe) with its footsteps,
contact forces, CoM and CoP, and the event log under it. Right: speed tracking (commanded vs
estimated vs true) on top, and tabs of grouped time series below.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from quickster_hil.recorder import paths as P


def _series(name: str, origin: str, contents: list[str] | None = None) -> rrb.TimeSeriesView:
    return rrb.TimeSeriesView(name=name, origin=origin, contents=contents or "$origin/**")


def _joint_views(quantity: str) -> list[rrb.TimeSeriesView]:
    base = f"{P.JOINTS}/{quantity}"
    return [_series(f"{quantity} legs", base, [P.joint(quantity, "left_leg"), P.joint(quantity, "right_leg")]),
            _series(f"{quantity} spine & arms", base, [P.joint(quantity, limb) for limb in
                                                       ("spine", "left_arm", "right_arm", "other")])]


def _tabs() -> rrb.Tabs:
    return rrb.Tabs(
        rrb.Vertical(_series("ALIP x, y [m]", P.ALIP, [f"{P.ALIP}/x/**", f"{P.ALIP}/y/**"]),
                     _series("ALIP L_x, L_y [kg m²/s]", P.ALIP, [f"{P.ALIP}/L_x/**", f"{P.ALIP}/L_y/**"]),
                     name="ALIP"),
        rrb.Vertical(rrb.StateTimelineView(name="States", origin=P.STATES),
                     _series("Leg length [m]", P.LEG_LENGTH, [f"{P.LEG_LENGTH}/length"]),
                     _series("Gait", P.GAIT), name="Gait"),
        rrb.Vertical(_series("Foot normal force [N]", f"{P.CONTACT}/fz"),
                     _series("CoP desired vs measured [m]", P.COP),
                     _series("Heights [m]", P.PLOTS, [f"{P.COM}/height/**", f"{P.BASE}/**"]), name="Contact & CoP"),
        rrb.Vertical(_series("QP status & iterations", P.QP, [f"{P.QP}/status", f"{P.QP}/iterations"]),
                     _series("Tick times [ms]", P.TIMING), name="QP & timing"),
        rrb.Vertical(_series("Covariance diagonal", f"{P.ESTIMATOR}/covariance"),
                     _series("Innovations", f"{P.ESTIMATOR}/innovation"),
                     _series("Estimate error vs truth, contacts", P.ESTIMATOR,
                             [f"{P.ESTIMATOR}/error/**", f"{P.ESTIMATOR}/contact_probability/**"]),
                     name="Estimator"),
        rrb.Grid(*_joint_views("q"), *_joint_views("qd"), name="Joint q, qd"),
        rrb.Grid(*_joint_views("tau_measured"), *_joint_views("tau_command"), name="Joint torques"),
        rrb.Vertical(_series("Messages per channel (recorder)", P.BUS, [f"{P.BUS_COUNT}/**", f"{P.BUS_UNKNOWN}/**"]),
                     _series("Decode errors", P.BUS,
                             [f"{P.BUS_DECODE_ERRORS}/**", f"{P.BUS_REPORTED}/decode_errors/**"]),
                     _series("Received, reported by heartbeats", f"{P.BUS_REPORTED}/received"), name="Bus"),
        rrb.Vertical(_series("IMU", P.IMU), _series("Foot wrenches in sole", f"{P.CONTACT}/wrench_in_sole"),
                     name="Sensors"),
        rrb.TextDocumentView(name="Config", origin=P.CONFIG),
    )


def default_blueprint() -> rrb.Blueprint:
    world = rrb.Spatial3DView(
        name="Robot (estimate solid, truth wireframe)", origin=P.WORLD,
        # No tracking_entity: Rerun 0.41 then puts the eye at a fixed, very short distance.
        eye_controls=rrb.EyeControls3D(position=(-2.2, -3.2, 1.8), look_target=(0.6, 0.0, 0.7),
                                       eye_up=(0.0, 0.0, 1.0)),
    )
    speed = rrb.Vertical(*[_series(f"Speed tracking {axis}", f"{P.VELOCITY}/{axis}") for axis in P.VELOCITY_AXES],
                         name="Speed tracking")
    left = rrb.Vertical(world, rrb.TextLogView(name="Events", origin=P.EVENTS), row_shares=[3, 1])
    right = rrb.Vertical(speed, _tabs(), row_shares=[1, 1])
    return rrb.Blueprint(rrb.Horizontal(left, right, column_shares=[3, 2]),
                         rrb.TimePanel(state="expanded"), collapse_panels=False)
