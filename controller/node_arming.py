"""The controller node's arming rules (a part of ControllerNode, in a file of its own): ARM and
DISARM requests, arming itself on a sim bus or with --arm, and the checks an ARM must pass —
the bus-check checks on ROBOT_STATE (controller/arming.py) and no second publisher on a state
channel heard within CONFLICT_ACTIVE_S. A successful ARM clears the latched conflicts."""

from __future__ import annotations

import sys

from controller.arming import BusKind
from controller.safety import SafetyState
from quickster_hil import channels

ARM_RETRY_S = 0.1  # s between automatic arming attempts
CONFLICT_ACTIVE_S = 1.0  # s wall: a second publisher heard this recently still refuses an ARM


def log(text: str) -> None:
    print(f"[controller] {text}", file=sys.stderr, flush=True)


class ArmingRules:
    """Needs the node's safety, arming, inputs, bus, auto_arm, arm_flag, next_arm_try,
    arm_result and conflicts_reported."""

    def _handle_arm_requests(self, now: float) -> None:
        requests = list(self.inputs.heard.arm_requests)
        self.inputs.heard.arm_requests.clear()
        for req in requests:
            if req.action == req.ACTION_DISARM:
                self.auto_arm = False
                self.safety.disarm(f"disarmed by {req.requester}")
                self.arm_result = f"arm request from {req.requester}: disarmed"
            elif self.safety.state is SafetyState.ARMED:
                self.arm_result = f"arm request from {req.requester}: already armed"
            else:
                refusal = self._try_arm(now, f"armed by {req.requester}")
                self.arm_result = f"arm request from {req.requester}: " + \
                                  (f"refused: {refusal}" if refusal else "armed")
            log(self.arm_result)

    def _auto_arm(self, now: float) -> None:
        kind = self.arming.kind(now)
        self.safety.wall_check = kind is not BusKind.SIM  # on a sim the robot's clock is the sim's
        if not self.auto_arm or self.safety.state is not SafetyState.DISARMED or now < self.next_arm_try:
            return
        if kind is BusKind.SIM or (kind is BusKind.ROBOT and self.arm_flag and self.arming.window_full(now)):
            self.next_arm_try = now + ARM_RETRY_S
            why = "sim bus (SIM_TRUTH seen)" if kind is BusKind.SIM else "--arm"
            if self._try_arm(now, f"armed: {why}") == "":
                self.auto_arm = False  # armed once; after a disarm or a fall only a request re-arms
        elif kind is BusKind.ROBOT and self.safety.reason == "not armed yet":
            self.safety.disarm("robot bus: waiting for an ARM request (or start with --arm)")

    def _try_arm(self, now: float, why: str) -> str:
        """Arm if the checks pass; return '' then, else the refusal naming each failed check."""
        live = [self.inputs.describe(ch, c) for ch, c in self.inputs.conflicts() if now - c.last_wall < CONFLICT_ACTIVE_S]
        if live:
            refusal = "; ".join(live)
        elif self.inputs.heard.robot_state is None:
            refusal = "no valid ROBOT_STATE yet"
        else:
            stats = self.bus.stats[channels.ROBOT_STATE]
            refusal = self.arming.refusal(self.arming.checks(now, stats.last_error))
        if refusal:
            if self.safety.state is SafetyState.DISARMED:
                self.safety.disarm(f"arm refused: {refusal}")
            return refusal
        for gate in self.inputs.gates.values():
            gate.conflict = None  # armed again: a new second publisher is reported anew
        self.conflicts_reported.clear()
        self.safety.arm(now, why)
        return ""

