"""The input constraint U = {u : G(u) <= 0} of a tclf config, written here independently of core/.

u = (v, omega) is recovered from a DriveCommand's wheel speeds (rad/s) with the chair geometry:
    v = r (w_R + w_L) / 2,   omega = r (w_R - w_L) / b      (r: wheel radius, b: track).

Members, as defined in core/include/tclf/core/constraints/:
  ball        G = ||u||^2 / beta^2 - 1                                    (ball.hpp, (82))
  asymmetric  G = ((v - c)/h)^2 + (omega/omega_max)^2 - 1,                (ellipse.hpp, (23))
              c = (v_fwd - v_rev)/2, h = (v_fwd + v_rev)/2
  wheel       G = ||(w_R, w_L) r / s||_p - 1, s = r * wheel_speed_max     (wheel_speed.hpp)
  diamond     G = max(|w_R|, |w_L|) r / s - 1 (the exact per-wheel box, for reference)

"wheelchair" = asymmetric ∩ wheel. The firmware combines members with a smooth log-sum-exp,
(1/kappa) log sum exp(kappa G_i) >= max_i G_i; this module checks the HARD max of the members,
which is <= the firmware's value. So "G_hard <= 0" is the weaker claim: a command that passes the
firmware's check passes this one; one that fails this one is outside U for sure.
"""
import math


def p_norm(a, b, p):
    m = max(abs(a), abs(b))
    if not m > 0.0 or not math.isfinite(m):
        return m
    return m * ((abs(a) / m) ** p + (abs(b) / m) ** p) ** (1.0 / p)


class Constraint:
    """G of one controller config (the parsed TOML as a dict)."""

    def __init__(self, config):
        chair, limits = config["chair"], config["limits"]
        cons = config.get("constraint", {})
        self.model = cons.get("model", "wheelchair")
        self.r = float(chair["wheel_radius_m"])
        self.b = float(chair["track_m"])
        self.v_fwd = float(limits["forward_speed_mps"])
        self.v_rev = float(limits["reverse_speed_mps"])
        self.omega_max = float(limits["yaw_rate_radps"])
        self.wheel_max = float(limits["wheel_speed_radps"])
        self.p = float(cons.get("p_norm", 16))
        self.beta = float(cons.get("ball_radius", 1.0))
        if self.model not in ("wheelchair", "ball", "asymmetric"):
            raise ValueError(f"constraint model {self.model!r}: tclf-hil knows wheelchair, "
                             "asymmetric and ball")

    def unicycle(self, left_radps, right_radps):
        v = self.r * (right_radps + left_radps) / 2.0
        omega = self.r * (right_radps - left_radps) / self.b
        return v, omega

    def members(self, left_radps, right_radps):
        """G of each member at the command, as a dict name -> value."""
        v, omega = self.unicycle(left_radps, right_radps)
        if self.model == "ball":
            return {"ball": (v * v + omega * omega) / (self.beta ** 2) - 1.0}
        c = 0.5 * (self.v_fwd - self.v_rev)
        h = 0.5 * (self.v_fwd + self.v_rev)
        out = {"asymmetric": ((v - c) / h) ** 2 + (omega / self.omega_max) ** 2 - 1.0}
        if self.model == "wheelchair":
            out["wheel"] = p_norm(right_radps, left_radps, self.p) / self.wheel_max - 1.0
        return out

    def G(self, left_radps, right_radps):
        """Hard max of the members (<= the firmware's log-sum-exp G)."""
        return max(self.members(left_radps, right_radps).values())
