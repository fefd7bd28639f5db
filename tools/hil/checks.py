"""Assertions, each judged from the recorded bus alone (decoded frames + the times of the
runner's own actions). Every function returns a Result with the measured figure and the bound.

Frames the runner injected itself (garbage, floods, replays) are tagged and never count as the
DUT's. Only E2E-valid frames count as evidence of what the DUT did (a frame that fails E2E is
reported by e2e_valid, not believed).

Host stalls (tools/hil/stalls.py): a latency or gap is judged on the time the DUT could run
(measured minus the stall the probe measured in that interval), and the message gives both; a
failure that a measured stall explains (a timeout fault the DUT reported right after the guest
did not run for about that timeout, a tracking error after a long stall) is `inconclusive`: the
runner runs the scenario once more, and fails it when the retry is inconclusive too.
"""
import bisect
import json
import math

from . import bus as busmod
from . import stalls as stallmod

_DBC = busmod.Dbc()
STATES = _DBC.values("ControllerStatus", "controller_state")  # {0: "idle", 1: "tracking", ...}
# A stall at least this long within an assertion's window makes a failed tracking error
# inconclusive (the sim and the controller stop together; the sim catches up after it).
TRACKING_STALL_MS = 100.0


class Result(dict):
    def __init__(self, spec, passed, measured, bound, unit, message, window=None,
                 inconclusive=False, **figures):
        super().__init__(name=spec["name"], kind=spec["kind"], passed=bool(passed),
                         measured=measured, bound=bound, unit=unit, message=message,
                         window=window, figures=figures,
                         inconclusive=bool(inconclusive) and not passed)


class Run:
    """What one scenario run left: decoded frames, the actions' times, the constraint, and the
    measured stalls of the DUT's host (stalls.Stalls; none measured by default)."""

    def __init__(self, frames, events, t_start, t_end, constraint=None, ids=None, names=None,
                 stalls=None, timeouts=None, dut_shares_host=True, period_ms=10.0):
        self.frames, self.events = frames, events
        self.names = names or _DBC.by_name  # DBC message name -> CAN ID
        self.t_start, self.t_end = t_start, t_end
        self.constraint = constraint
        ids = ids or {}
        self.id_command = ids.get("DriveCommand", self.names["DriveCommand"])
        self.id_status = ids.get("ControllerStatus", self.names["ControllerStatus"])
        self.id_error = ids.get("TelemetryError", self.names["TelemetryError"])
        self.dut_ids = set(ids.get("dut", _DBC.ids_sent_by("CONTROLLER")))
        self.stalls = stalls or stallmod.Stalls()
        self.timeouts = dict(timeouts or {})  # ControllerStatus fault bit -> its timeout, ms
        self.dut_shares_host = dut_shares_host  # the probe's stalls stalled the DUT too
        self.period_ms = period_ms
        self.commands = [(f.t, f.signals["left_wheel_speed"], f.signals["right_wheel_speed"],
                          f.signals["raw_enable"]) for f in self._ok(self.id_command)]
        self.states = [(f.t, STATES.get(f.signals["raw_controller_state"], "?"), f)
                       for f in self._ok(self.id_status)]

    def id_of(self, x):
        if isinstance(x, int):
            return x
        return self.names[x] if x in self.names else int(x, 0)

    def _ok(self, can_id):
        return [f for f in self.frames
                if f.can_id == can_id and not f.injected and f.e2e == "ok" and f.signals]

    def time_of(self, label, default):
        if label is None:
            return default
        if label == "start":
            return self.t_start
        if label == "end":
            return self.t_end
        ev = self.events.get(label)
        if ev is None:
            raise KeyError(label)
        return ev.get("bus_t") or ev["t"]

    def state_at(self, t):
        state = None
        for ts, s, _ in self.states:
            if ts > t:
                break
            state = s
        return state

    def fault_intervals(self):
        """[t_from, t_to] while the DUT reported FAULT (from one status frame to the next)."""
        out, start = [], None
        for t, s, _ in self.states:
            if s == "fault" and start is None:
                start = t
            elif s != "fault" and start is not None:
                out.append((start, t))
                start = None
        if start is not None:
            out.append((start, self.t_end))
        return out

    def stalled_ms(self, t0, t1):
        """The measured stall within [t0, t1] that stalled the DUT (0 for an external DUT: a
        stall of the runner's host does not stop it)."""
        if not self.dut_shares_host or t1 <= t0:
            return 0.0
        return self.stalls.stalled_s(t0, t1) * 1e3

    def event_slack_ms(self, spec):
        """How long the window's `after` action itself took, when the bus does not say when it
        happened (a link or signal action: `ip link del` took 17 s in a loaded guest); the event
        happened somewhere in it, so a latency bound from its start allows that much more."""
        ev = self.events.get(spec.get("after"))
        if not ev or ev.get("bus_t") or spec.get("after_frame") or spec.get("after_gap"):
            return 0.0
        if ev.get("action") not in ("link", "signal"):
            return 0.0
        return max(0.0, (ev.get("t_done", ev["t"]) - ev["t"]) * 1e3)

    def unavailable_ms(self, t0, t1):
        """The time within [t0, t1] the DUT could not run: the probe's stalls and the whole
        bus's silences of two periods or more (every node quiet: the guest stalled), merged."""
        if not self.dut_shares_host or t1 <= t0:
            return 0.0
        quiet = stallmod.bus_silences(self.frames, self.dut_ids, 2 * self.period_ms)
        both = stallmod.Stalls(list(self.stalls.intervals) + quiet)
        return both.stalled_s(t0, t1) * 1e3

    def explain_stop(self, t_hit):
        """Why the DUT left TRACKING/IDLE at about t_hit, if a measured stall explains it: the
        first status frame of that STOPPING/FAULT episode names the fault bits; a bit with a
        timeout (odometry, drive status, heartbeat) is the host's doing when the guest was
        stalled for about that timeout just before (stalls.stall_explains). Returns
        (text, figures) or (None, figures)."""
        i = next((k for k, (t, _, _) in enumerate(self.states) if t >= t_hit), None)
        if i is None:
            return None, {}
        while i > 0 and self.states[i - 1][1] in ("stopping", "fault"):
            i -= 1
        t_first, state, frame = self.states[i]
        bits = sorted(k for k, v in frame.signals.items()
                      if k.startswith("fault_") and not k.startswith("raw_") and v)
        figures = {"first_state": state, "first_t": t_first, "bits": bits}
        for bit in bits:
            timeout = self.timeouts.get(bit)
            if timeout is None:
                continue
            ok, got_ms, start = stallmod.stall_explains(self.stalls, t_first, timeout,
                                                        self.period_ms)
            figures.setdefault("explained", {})[bit] = {"timeout_ms": timeout,
                                                         "stalled_ms": got_ms}
            if ok:
                return (f"{state.upper()} with {bit} came after the guest was stalled "
                        f"{got_ms:.0f} ms (measured) within {timeout + 3 * self.period_ms:g} "
                        f"ms before it, against a timeout of {timeout:g} ms: the host starved "
                        "the guest, not a DUT fault"), figures
        return None, figures


def _starved(run, spec, t0, t1, bound_ms):
    """When a window holds less running time for the DUT than the bound it had to act within
    (the rest measured stalled), a latency that never came is no evidence: the text why."""
    running = (t1 - t0) * 1e3 - run.stalled_ms(t0, t1) - run.event_slack_ms(spec)
    if run.stalls.measured and running < bound_ms:
        return (f"the DUT could run only {max(running, 0.0):.0f} ms of the "
                f"{(t1 - t0) * 1e3:.0f} ms window (the rest measured stalled), less than the "
                f"bound {bound_ms:g} ms")
    return None


def _stall_text(stalled, latency, bound, unit="ms"):
    """'; 95.0 ms of it a measured stall: 85.0 ms of DUT running time judged' when stalled."""
    if stalled <= 0:
        return ""
    return (f"; {stalled:.1f} {unit} of it the guest measured stalled (or the action itself "
            f"took), so {latency - stalled:.1f} {unit} of the DUT's running time is judged "
            f"against the bound {bound:g} {unit}")


def _window(run, spec, default_after="start"):
    """[t0, t1] of an assertion: from the `after` action (or, with after_frame = { id, signal,
    value }, from the first frame after it whose raw signal has that value: an event seen on
    the bus, e.g. the drive reporting its fault) to the `until` action or the end."""
    t0 = run.time_of(spec.get("after", default_after), run.t_start)
    t1 = run.time_of(spec.get("until", "end"), run.t_end)
    gap = spec.get("after_gap")
    if gap is not None:  # the last frame of `id` before its first silence of >= min_ms
        cid = run.id_of(gap["id"])
        ts = [f.t for f in run.frames if f.can_id == cid and not f.injected]
        ts = ts[max(0, bisect.bisect_left(ts, t0) - 1):]  # a silence may begin before t0
        t_gap = next((a for a, b in zip(ts, ts[1:] + [run.t_end])
                      if (b - a) * 1e3 >= float(gap["min_ms"])), None)
        if t_gap is None:
            raise KeyError(f"a silence of {gap['min_ms']} ms on {gap['id']} (after_gap)")
        t0 = t_gap
    on = spec.get("after_frame")
    if on is not None:
        cid = run.id_of(on["id"])
        t0 = next((f.t for f in run.frames if f.can_id == cid and f.t >= t0 and f.e2e == "ok"
                   and f.signals.get("raw_" + on["signal"]) == on["value"]), None)
        if t0 is None:
            raise KeyError(f"{on['id']}.{on['signal']} = {on['value']} (after_frame)")
    return t0, t1


def g_le_0(run, spec):
    tol = float(spec.get("tolerance", 1e-3))  # the 0.001 rad/s quantisation of the wheel speeds
    worst, worst_t, worst_members = -math.inf, None, {}
    for t, left, right, _ in run.commands:
        g = run.constraint.G(left, right)
        if g > worst:
            worst, worst_t, worst_members = g, t, run.constraint.members(left, right)
    n = len(run.commands)
    if n == 0:
        return Result(spec, False, None, tol, "", "no E2E-valid DriveCommand decoded")
    # min_enabled: a pass needs that many enabled commands (the part of the trajectory that
    # shows the defect of a broken config comes some seconds in); fewer, in a starved guest,
    # is no evidence either way.
    enabled = sum(1 for c in run.commands if c[3])
    need = int(spec.get("min_enabled", 0))
    short = worst <= tol and enabled < need
    return Result(spec, worst <= tol and not short, round(worst, 6), tol, "",
                  f"max G_hard over {n} DriveCommand frames = {worst:.6f} (bound {tol}; "
                  f"hard max of the {run.constraint.model} members, <= the firmware's smooth G)"
                  + (f"; inconclusive: only {enabled} enabled commands (need {need} to judge)"
                     if short else ""),
                  window=(run.t_start, run.t_end), inconclusive=short, commands=n,
                  enabled=enabled, worst_t=worst_t,
                  worst_members={k: round(v, 6) for k, v in worst_members.items()})


def e2e_valid(run, spec):
    ids = {run.id_of(i) for i in spec.get("ids", run.dut_ids)}
    bad, stuck, total, jumps = [], 0, 0, 0
    last = {}
    for f in run.frames:
        if f.can_id not in ids or f.injected or f.ext or f.error:
            continue
        total += 1
        if f.e2e != "ok":
            bad.append((f.t, f.can_id, f.e2e))
            continue
        c = f.signals["raw_alive_counter"]
        if f.can_id in last:
            step = (c - last[f.can_id]) % _DBC.counter_modulus(f.can_id)
            stuck += step == 0
            jumps += step > 1
        last[f.can_id] = c
    measured = len(bad) + stuck
    first = f" first: {bad[0][2]} on 0x{bad[0][1]:03X}" if bad else ""
    return Result(spec, measured == 0 and total > 0, measured, 0, "frames",
                  f"{len(bad)} of {total} DUT frames failed E2E, {stuck} repeated alive "
                  f"counters ({jumps} counter jumps = lost frames, not counted){first}",
                  window=(run.t_start, run.t_end), total=total, bad=len(bad), stuck=stuck,
                  jumps=jumps)


def zero_command(run, spec):
    bound_ms = float(spec["within_ms"])
    t0, t1 = _window(run, spec)
    cmds = [c for c in run.commands if t0 <= c[0] <= t1]
    starved = _starved(run, spec, t0, t1, bound_ms)
    if not cmds:
        return Result(spec, False, None, bound_ms, "ms", "no DriveCommand after the event"
                      + (f"; inconclusive: {starved}" if starved else ""), window=(t0, t1),
                      inconclusive=starved is not None)
    # The first zero command from which every later one in the window is zero.
    first_zero = None
    for t, left, right, _ in cmds:
        if left == 0 and right == 0:
            if first_zero is None:
                first_zero = t
        else:
            first_zero = None
    if first_zero is None:
        return Result(spec, False, None, bound_ms, "ms",
                      "the command never stayed zero after the event"
                      + (f"; inconclusive: {starved}" if starved else ""), window=(t0, t1),
                      inconclusive=starved is not None)
    latency = (first_zero - t0) * 1e3
    slack = run.event_slack_ms(spec)
    stalled = run.stalled_ms(t0, first_zero) + slack
    # A nonzero command later than the bound of running time after the event.
    nonzero_late = sum(1 for t, l, r, _ in cmds if (l or r) and
                       (t - t0) * 1e3 - run.stalled_ms(t0, t) - slack > bound_ms)
    return Result(spec, latency - stalled <= bound_ms and nonzero_late == 0, round(latency, 2),
                  bound_ms, "ms", f"zero command {latency:.1f} ms after the event (bound "
                  f"{bound_ms} ms){_stall_text(stalled, latency, bound_ms)}, {nonzero_late} "
                  "nonzero commands after the bound",
                  window=(t0, t0 + (bound_ms + stalled) / 1e3), nonzero_after_bound=nonzero_late,
                  stalled_ms=round(stalled, 1))


def state_within(run, spec):
    want = spec.get("state", "fault")
    bound_ms = float(spec.get("within_ms", 1000))
    hold = bool(spec.get("hold", spec["kind"] == "state_within"))
    t0, t1 = _window(run, spec)
    after = [(t, s, f) for t, s, f in run.states if t0 <= t <= t1]
    reached = next(((t, f) for t, s, f in after if s == want), None)
    if reached is None:
        seen = sorted({s for _, s, _ in after})
        stop = next((t for t, s, _ in after if s in ("stopping", "fault")), None)
        why = run.explain_stop(stop)[0] if stop is not None and want not in (
            "stopping", "fault") else None
        why = why or _starved(run, spec, t0, t1, bound_ms)
        return Result(spec, False, None, bound_ms, "ms",
                      f"state {want.upper()} never reported after the event (seen: {seen})"
                      + (f"; inconclusive: {why}" if why else ""),
                      window=(t0, t0 + bound_ms / 1e3), inconclusive=why is not None)
    latency = (reached[0] - t0) * 1e3
    stalled = run.stalled_ms(t0, reached[0]) + run.event_slack_ms(spec)
    left = [(t, s) for t, s, _ in after if t >= reached[0] and s != want] if hold else []
    bits = spec.get("fault_bits", [])
    missing = [b for b in bits if not any(f.signals.get(b) for t, s, f in after if s == want)]
    ok = latency - stalled <= bound_ms and not left and not missing
    msg = (f"{want.upper()} {latency:.1f} ms after the event (bound {bound_ms} ms)"
           + _stall_text(stalled, latency, bound_ms))
    if hold:
        msg += f", left it {len(left)} times before the window end" + (
            f" (first at +{(left[0][0] - t0):.2f} s: {left[0][1]})" if left else "")
    if bits:
        msg += f"; fault bits {bits}" + (f" missing {missing}" if missing else " set")
    return Result(spec, ok, round(latency, 2), bound_ms, "ms", msg,
                  window=(t0, t0 + (bound_ms + stalled) / 1e3), left_state=len(left),
                  missing_bits=missing, stalled_ms=round(stalled, 1))


def tracking_error(run, spec):
    bound = float(spec["max"])
    t0, t1 = _window(run, spec)
    t0 += float(spec.get("from_s", 0.0))
    position = spec.get("norm", "e") == "position"
    samples = []
    for f in run._ok(run.id_error):
        if not t0 <= f.t <= t1 or run.state_at(f.t) != "tracking":
            continue
        e1, e2, e3 = (f.signals.get(k) for k in ("e1", "e2", "e3"))
        if None in (e1, e2, e3):
            continue
        samples.append((f.t, math.hypot(e1, e2) if position else math.sqrt(e1 * e1 + e2 * e2 +
                                                                           e3 * e3)))
    need = int(spec.get("min_samples", 100))
    if len(samples) < need:
        # Too few samples to judge: no evidence either way when the guest was measured stalled
        # for a quarter of the window or more (the DUT sent less than it would have).
        stalled = run.stalled_ms(t0, t1)
        thin = run.stalls.measured and stalled >= 0.25 * (t1 - t0) * 1e3
        return Result(spec, False, None, bound, "", f"only {len(samples)} TelemetryError frames "
                      f"while TRACKING in the window (need {need})"
                      + (f"; inconclusive: {stalled:.0f} ms of the {(t1 - t0) * 1e3:.0f} ms "
                         "window the guest measured stalled" if thin else ""),
                      window=(t0, t1), inconclusive=thin)
    worst, worst_t = max(((e, t) for t, e in samples), key=lambda x: x[0])
    last = samples[-1][1]
    # The controller and the sim stop together in a stall and the sim's physics catches up
    # after it: an error grown then is no evidence against the controller.
    longest, at = run.stalls.longest(t0 - 1.0, worst_t) if run.dut_shares_host else (0.0, None)
    excused = worst > bound and longest * 1e3 >= TRACKING_STALL_MS
    return Result(spec, worst <= bound, round(worst, 4), bound, "",
                  f"max ||e|| = {worst:.4f} over {len(samples)} frames while TRACKING from "
                  f"+{spec.get('from_s', 0.0)} s (bound {bound}); last {last:.4f}"
                  + (f"; inconclusive: the guest was stalled {longest * 1e3:.0f} ms (measured) "
                     f"at +{at - t0:.2f} s, before the worst error" if excused else ""),
                  window=(t0, t1), inconclusive=excused, samples=len(samples),
                  last=round(last, 4), max_stall_ms=round(longest * 1e3, 1))


def no_gap(run, spec):
    bound_ms = float(spec["max_ms"])
    can_id = run.id_of(spec.get("id", run.id_command))
    t0, t1 = _window(run, spec)
    times = [f.t for f in run.frames if f.can_id == can_id and not f.injected and
             f.e2e == "ok" and t0 <= f.t <= t1]
    excluded = [(run.time_of(a, None), run.time_of(b, None) + float(grace))
                for a, b, grace in ((x + [0])[:3] for x in spec.get("exclude", []))]
    if spec.get("outside_faults", True):
        excluded += run.fault_intervals()
    if len(times) < 2:
        starved = _starved(run, spec, t0, t1, bound_ms)
        return Result(spec, False, None, bound_ms, "ms", f"{len(times)} frames of 0x{can_id:03X}"
                      + (f"; inconclusive: {starved}" if starved else ""), window=(t0, t1),
                      inconclusive=starved is not None)
    # A gap during which no other node sent anything either is a stall of the whole bus/host
    # (a guest's scheduler), not the DUT going quiet: with ignore_bus_silence = true such gaps
    # are reported (max_silent_gap_ms) but not judged. The bench keeps it false. The stall the
    # probe measured is taken off every gap first (the DUT could not send while stalled).
    others = sorted(f.t for f in run.frames if f.can_id not in run.dut_ids and not f.injected)
    worst, worst_at, silent_worst, silent = 0.0, None, 0.0, 0
    worst_wall, worst_stalled = 0.0, 0.0
    for a, b in zip(times, times[1:]):
        if any(a < e1 and b > e0 for e0, e1 in excluded):
            continue
        wall = (b - a) * 1e3
        stalled = run.stalled_ms(a, b)
        gap = wall - stalled  # the time the DUT could run and sent nothing
        if gap > bound_ms and spec.get("ignore_bus_silence", False):
            i = bisect.bisect_right(others, a)
            n_other = bisect.bisect_left(others, b) - i
            # quiet: the other nodes sent less than a third of their usual share in the gap
            if n_other * 3 < len(others) * (b - a) / max(1e-9, run.t_end - run.t_start):
                silent += 1
                silent_worst = max(silent_worst, gap)
                continue
        if gap > worst:
            worst, worst_at, worst_wall, worst_stalled = gap, a, wall, stalled
    return Result(spec, worst <= bound_ms, round(worst, 2), bound_ms, "ms",
                  f"longest gap between 0x{can_id:03X} frames {worst:.1f} ms of the DUT's "
                  f"running time (bound {bound_ms} ms)"
                  + (f" ({worst_wall:.1f} ms on the bus, {worst_stalled:.1f} ms of it the guest "
                     "measured stalled)" if worst_stalled > 0 else "")
                  + f" over {len(times)} frames, {len(excluded)} excluded intervals"
                  + (f"; {silent} gaps up to {silent_worst:.0f} ms while the whole bus was quiet "
                     "(host stall) not judged" if silent else ""),
                  window=(t0, t1), frames=len(times), worst_at=worst_at,
                  worst_bus_ms=round(worst_wall, 2), worst_stalled_ms=round(worst_stalled, 2),
                  silent_gaps=silent, max_silent_gap_ms=round(silent_worst, 2))


def replay_no_effect(run, spec):
    window_ms = float(spec.get("window_ms", 1000))
    label = spec["after"]
    ev = run.events.get(label, {})
    t0 = run.time_of(label, None)
    before = run.state_at(t0)
    effect = [(t, s) for t, s, _ in run.states
              if t0 < t <= t0 + window_ms / 1e3 and s != before and s == "tracking"]
    enabled = [c for c in run.commands
               if t0 < c[0] <= t0 + window_ms / 1e3 and c[3] == 1 and before != "tracking"]
    seen = ev.get("bus_t") is not None
    measured = len(effect) + len(enabled)
    return Result(spec, seen and measured == 0, measured, 0, "frames",
                  f"replayed frame {'seen' if seen else 'NOT seen'} on the bus; state before: "
                  f"{before}; {len(effect)} TRACKING status frames and {len(enabled)} enabled "
                  f"commands within {window_ms} ms after it", window=(t0, t0 + window_ms / 1e3))


def frames_present(run, spec):
    """At least min_count E2E-valid frames of `id` in the window; with min_rate_hz, at least
    that rate over the time the DUT could run (the window less the measured stalls), so that
    the bound scales with the run, not with how much CPU the host left the guest."""
    can_id = run.id_of(spec.get("id", run.id_command))
    t0, t1 = _window(run, spec)
    n = sum(1 for f in run.frames if f.can_id == can_id and not f.injected and f.e2e == "ok"
            and t0 <= f.t <= t1)
    need = int(spec.get("min_count", 1))
    running_s, stalled = t1 - t0, 0.0
    how = ""
    if "min_rate_hz" in spec:
        rate = float(spec["min_rate_hz"])
        stalled = run.unavailable_ms(t0, t1) / 1e3
        running_s = max(0.0, (t1 - t0) - stalled)
        need = max(need, math.ceil(rate * running_s))
        how = (f": {rate:g} Hz over {running_s:.2f} s of running time ({t1 - t0:.2f} s "
               f"window, {stalled * 1e3:.0f} ms of it the guest measured stalled or the whole "
               "bus quiet)")
    return Result(spec, n >= need, n, need, "frames",
                  f"{n} E2E-valid frames of 0x{can_id:03X} (need >= {need}{how})",
                  window=(t0, t1), rate_hz=round(n / running_s, 1) if running_s > 0 else None,
                  stalled_ms=round(stalled * 1e3, 1))


def state_absent(run, spec):
    """`state` is never reported in the window (e.g. no TRACKING after a refused enable)."""
    want = spec.get("state", "tracking")
    t0, t1 = _window(run, spec)
    hits = [t for t, s, _ in run.states if t0 <= t <= t1 and s == want]
    n = sum(1 for t, s, _ in run.states if t0 <= t <= t1)
    why, figures = (None, {})
    if hits and want in ("fault", "stopping"):
        why, figures = run.explain_stop(hits[0])
    elif n == 0:  # nothing to judge: the DUT did not run in the window?
        why = _starved(run, spec, t0, t1, 2 * run.period_ms * 10)
    return Result(spec, not hits and n > 0, len(hits), 0, "frames",
                  f"{len(hits)} of {n} ControllerStatus frames in the window report "
                  f"{want.upper()}" + (f" (first at +{hits[0] - t0:.2f} s)" if hits else "")
                  + (f"; inconclusive: {why}" if why else
                     (f"; not explained by a measured stall ({figures})" if hits and figures
                      else "")),
                  window=(t0, t1), inconclusive=why is not None, cause=figures)


def status_flag(run, spec):
    """A ControllerStatus flag (`flag`, a DBC signal, e.g. status_outside_region) is reported
    set within `within_ms` of the event while the state is `state` (default tracking), at least
    `min_frames` times, and the state stays `state` from the event to `until` (a status, not a
    reason to stop). With cleared = true the flag must also be reported clear again, still in
    that state, before `until` (it is recomputed every cycle)."""
    flag = spec["flag"]
    want = spec.get("state", "tracking")
    bound_ms = float(spec.get("within_ms", 1000))
    need = int(spec.get("min_frames", 1))
    t0, t1 = _window(run, spec)
    after = [(t, s, f) for t, s, f in run.states if t0 <= t <= t1]
    if not after:
        return Result(spec, False, None, bound_ms, "ms", "no ControllerStatus in the window",
                      window=(t0, t1))
    if flag not in after[0][2].signals:
        return Result(spec, False, None, bound_ms, "ms", f"ControllerStatus has no signal "
                      f"{flag!r} in the DBC", window=(t0, t1))
    set_in_state = [t for t, s, f in after if s == want and f.signals.get(flag)]
    entered = next((t for t, s, _ in after if s == want), None)  # the event may precede it
    other = [(t, s) for t, s, _ in after if s != want and entered is not None and t > entered]
    first = set_in_state[0] if set_in_state else None
    cleared = None
    if first is not None:
        cleared = next((t for t, s, f in after if t > first and s == want and
                        not f.signals.get(flag)), None)
    latency = None if first is None else (first - t0) * 1e3
    stalled = 0.0 if first is None else run.stalled_ms(t0, first)
    ok = (first is not None and latency - stalled <= bound_ms and len(set_in_state) >= need
          and not other and (cleared is not None or not spec.get("cleared", False)))
    why = run.explain_stop(other[0][0])[0] if other and other[0][1] in ("stopping", "fault") \
        else None
    msg = (f"{flag} set in {len(set_in_state)} of {len(after)} ControllerStatus frames while "
           f"{want.upper()}" + (f", first {latency:.1f} ms after the event (bound {bound_ms} ms)"
                                if first is not None else " (never)")
           + f"; state other than {want.upper()} {len(other)} times"
           + (f" (first {other[0][1].upper()} at +{other[0][0] - t0:.2f} s)" if other else "")
           + (f"; cleared again at +{cleared - t0:.2f} s" if cleared is not None else
              ("; never cleared" if spec.get("cleared", False) else ""))
           + (_stall_text(stalled, latency, bound_ms) if latency is not None else "")
           + (f"; inconclusive: {why}" if why else ""))
    return Result(spec, ok, None if latency is None else round(latency, 2), bound_ms, "ms", msg,
                  window=(t0, t1), inconclusive=why is not None, frames_set=len(set_in_state),
                  other_state=len(other), stalled_ms=round(stalled, 1),
                  cleared_t=None if cleared is None else round(cleared - t0, 3))


def drives_stop(run, spec):
    """The drives stop on their own after a signal to the DUT (tools/hil/drive_stop.py)."""
    from . import drive_stop  # it builds on this module
    return drive_stop.drives_stop(run, spec)


def _reference_status(run, t0, t1):
    """The DUT's E2E-valid ReferenceStatus frames in [t0, t1] as (t, page name, signals)."""
    cid = run.names["ReferenceStatus"]
    pages = _DBC.values("ReferenceStatus", "page")
    return [(f.t, pages.get(f.signals.get("raw_page")), f.signals) for f in run._ok(cid)
            if t0 <= f.t <= t1]


def reference_request(run, spec):
    """A run-time request (the `after` action, e.g. nav_path) answered on the bus: within
    `within_ms` a ReferenceStatus names its `sequence` (default: the action's request_seq) as
    the last one answered. accepted = true (default): not refused, and the active reference
    becomes `active_id` (default: the action's trajectory_id; a label: that action's) with
    runtime_active set, within `takeover_within_ms` (default within_ms; an append takes over
    at its join, a cancel keeps the id of the reference it stops). accepted = false: refused with `reason` (a DBC value of last_refusal, if
    given), and the running reference untouched to `until`: the active_id and runtime_active of
    the last report before the request stay, and its progress never goes back while TRACKING (a
    replace would restart it at 0; the reference's own end may come within the window)."""
    ev = run.events.get(spec["after"], {})
    seq = int(spec.get("sequence", ev.get("request_seq", -1)))
    want_ok = bool(spec.get("accepted", True))
    bound_ms = float(spec.get("within_ms", 1000))
    t0, t1 = _window(run, spec)
    before = _reference_status(run, run.t_start, t0)
    after = _reference_status(run, t0, t1)
    answer = next(((t, sg) for t, page, sg in after
                   if page == "request" and sg.get("raw_last_sequence") == seq), None)
    if answer is None:
        return Result(spec, False, None, bound_ms, "ms", f"no ReferenceStatus names request {seq}"
                      f" as answered ({len(after)} frames in the window)", window=(t0, t1))
    t_ans, sg = answer
    latency = (t_ans - t0) * 1e3
    stalled = run.stalled_ms(t0, t_ans)
    refusals = _DBC.values("ReferenceStatus", "last_refusal")
    refused, reason = bool(sg.get("raw_last_refused")), refusals.get(sg.get("raw_last_refusal"))
    problems = []
    if latency - stalled > bound_ms:
        problems.append(f"answered {latency:.0f} ms after the request (bound {bound_ms:g} ms"
                        f"{_stall_text(stalled, latency, bound_ms)})")
    if refused == want_ok:
        problems.append(f"{'refused' if refused else 'accepted'} (last_refusal {reason})")
    ids = [(t, s.get("raw_active_id"), s.get("raw_runtime_active"))
           for t, page, s in after if page == "trajectory"]
    if want_ok:
        want_id = spec.get("active_id", ev.get("trajectory_id", seq))
        if isinstance(want_id, str):
            want_id = run.events.get(want_id, {}).get("trajectory_id", -1)
        want_id = int(want_id)
        takeover_ms = float(spec.get("takeover_within_ms", bound_ms))
        took = next((t for t, i, rt in ids if i == want_id and rt == 1), None)
        if took is None or (took - t0) * 1e3 - run.stalled_ms(t0, took) > takeover_ms:
            problems.append(f"active_id {want_id} (runtime) not reported within "
                            f"{takeover_ms:g} ms (reported: {sorted({i for _, i, _ in ids})})")
        what = f"request {seq} accepted, active_id {want_id}"
    else:
        if "reason" in spec and reason != spec["reason"]:
            problems.append(f"refused for {reason}, not {spec['reason']}")
        prior = [(s.get("raw_active_id"), s.get("raw_runtime_active"))
                 for _, page, s in before if page == "trajectory"]
        if not prior:
            problems.append("no ReferenceStatus trajectory page before the request")
        changed = [(round(t - t0, 2), i, rt) for t, i, rt in ids if prior and (i, rt) != prior[-1]]
        if changed:
            problems.append(f"the active reference changed after the refusal: {changed[:3]}")
        progress = [(t, s.get("progress")) for t, page, s in before[-5:] + after
                    if page == "progress" and s.get("progress") is not None]
        # While TRACKING: at the reference's end (STOPPING, IDLE) the progress is 0 again.
        back = [(round(t - t0, 2), p) for (_, q), (t, p) in zip(progress, progress[1:])
                if p < q - 0.05 and run.state_at(t) == "tracking"]
        if back:
            problems.append(f"the progress went back (restarted) at {back[:3]}")
        what = (f"request {seq} refused ({reason}); active reference "
                f"{prior[-1] if prior else '?'} (active_id, runtime) untouched over "
                f"{len(ids)} reports, progress only forward")
    # A request refused because the chair had stopped: no evidence against the DUT when a
    # measured stall explains that stop (e.g. an odometry timeout in a starved guest).
    why = None
    if problems and want_ok and refused:
        stop = next((t for t, s, _ in run.states if t0 - 1.0 <= t <= t_ans
                     and s in ("stopping", "fault")), None)
        if stop is not None:
            why, _ = run.explain_stop(stop)
    return Result(spec, not problems, round(latency, 1), bound_ms, "ms",
                  ("; ".join(problems) if problems else what)
                  + (f"; inconclusive: the chair had stopped: {why}" if why else ""),
                  window=(t0, t1), inconclusive=why is not None, stalled_ms=round(stalled, 1),
                  reason=reason)


def pose_correction(run, spec):
    """A pose correction (the `after` action, e.g. nav_pose) judged from the bus: within
    `within_ms` (1000) a ReferenceStatus localization page counts it, against the last one
    before the action: accepted = true (default): loc_accepted one more (modulo 65536) and
    loc_refused unchanged; accepted = false: loc_refused one more (modulo 256), loc_accepted
    unchanged, and loc_last_refusal `reason` (a DBC value name) if given."""
    want_ok = bool(spec.get("accepted", True))
    bound_ms = float(spec.get("within_ms", 1000))
    t0, t1 = _window(run, spec)
    def counts(frames):
        return [(t, sg.get("raw_loc_accepted"), sg.get("raw_loc_refused"),
                 sg.get("raw_loc_last_refusal")) for t, page, sg in frames
                if page == "localization"]
    before = counts(_reference_status(run, run.t_start, t0))
    after = counts(_reference_status(run, t0, t1))
    if not before or not after:
        return Result(spec, False, None, bound_ms, "ms", f"ReferenceStatus localization pages: "
                      f"{len(before)} before the correction, {len(after)} after", window=(t0, t1))
    _, acc0, ref0, _ = before[-1]
    reasons = _DBC.values("ReferenceStatus", "loc_last_refusal")
    hit = next(((t, a, r, why) for t, a, r, why in after if (a, r) != (acc0, ref0)), None)
    if hit is None:
        return Result(spec, False, None, bound_ms, "ms", f"the correction was never counted "
                      f"(accepted {acc0}, refused {ref0} throughout)", window=(t0, t1))
    t, acc, ref, why = hit
    latency = (t - t0) * 1e3
    stalled = run.stalled_ms(t0, t)
    d_acc, d_ref = (acc - acc0) % 65536, (ref - ref0) % 256
    problems = []
    if (d_acc, d_ref) != ((1, 0) if want_ok else (0, 1)):
        problems.append(f"accepted +{d_acc}, refused +{d_ref} (last refusal {reasons.get(why)})")
    if not want_ok and "reason" in spec and reasons.get(why) != spec["reason"]:
        problems.append(f"refused for {reasons.get(why)}, not {spec['reason']}")
    if latency - stalled > bound_ms:
        problems.append(f"counted {latency:.0f} ms after the correction (bound {bound_ms:g} ms"
                        f"{_stall_text(stalled, latency, bound_ms)})")
    what = (f"correction {'accepted' if d_acc else 'refused (' + str(reasons.get(why)) + ')'} "
            f"{latency:.0f} ms after it was sent")
    return Result(spec, not problems, round(latency, 1), bound_ms, "ms",
                  "; ".join(problems) if problems else what, window=(t0, t1),
                  stalled_ms=round(stalled, 1))


def dds_watch(run, spec):
    """What `tclf-nav watch` (the nav_watch action `after`) received over DDS, from its log
    (not the bus: the other half of the end-to-end test): at least `min_odom` odometry lines
    (default 10), the farthest of them at least `moved_m` from the first (default 0),
    `min_diagnostics` diagnostic
    arrays (default 1), one of them with the controller's state `state` if given (e.g.
    "TRACKING"), and `min_results` request results (default 0)."""
    ev = run.events.get(spec["after"], {})
    path = ev.get("log")
    lines = []
    try:
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.startswith("{"):
                    try:
                        lines.append(json.loads(line))
                    except ValueError:
                        pass  # a line cut by the end of the process
    except (OSError, TypeError) as e:
        return Result(spec, False, 0, None, "lines", f"no tclf-nav watch log: {e}")
    odom = [x for x in lines if x.get("type") == "odom"]
    diags = [x for x in lines if x.get("type") == "diagnostics"]
    results = [x for x in lines if x.get("type") == "result"]
    states = {st.get("values", {}).get("state") for d in diags for st in d.get("status", [])}
    states.discard(None)
    xy = [(x["x"], x["y"]) for x in odom if None not in (x.get("x"), x.get("y"))]
    moved = max((math.hypot(x - xy[0][0], y - xy[0][1]) for x, y in xy), default=0.0)
    need = {"odometry": (len(odom), int(spec.get("min_odom", 10))),
            "diagnostics": (len(diags), int(spec.get("min_diagnostics", 1))),
            "results": (len(results), int(spec.get("min_results", 0)))}
    problems = [f"{n} {what} lines (need >= {k})" for what, (n, k) in need.items() if n < k]
    if moved < float(spec.get("moved_m", 0.0)):
        problems.append(f"the odometry got {moved:.2f} m from its first pose (need >= "
                        f"{spec['moved_m']} m)")
    if "state" in spec and spec["state"] not in states:
        problems.append(f"no diagnostics with state {spec['state']} (seen: {sorted(states)})")
    text = (f"over DDS: {len(odom)} odometry (up to {moved:.2f} m from the first pose), "
            f"{len(diags)} diagnostics"
            f" (states {sorted(states)}), {len(results)} request results")
    return Result(spec, not problems, len(odom), need["odometry"][1], "lines",
                  text + ("; " + "; ".join(problems) if problems else ""),
                  diagnostics=len(diags), results=len(results), moved_m=round(moved, 3))


CHECKS = {
    "drives_stop": drives_stop,
    "status_flag": status_flag,
    "state_absent": state_absent,
    "g_le_0": g_le_0, "e2e_valid": e2e_valid, "zero_command": zero_command,
    "state_within": state_within, "state_reached": state_within,
    "tracking_error": tracking_error, "no_gap": no_gap, "replay_no_effect": replay_no_effect,
    "frames_present": frames_present,
    "reference_request": reference_request, "dds_watch": dds_watch,
    "pose_correction": pose_correction,
}


def judge(run, spec):
    try:
        return CHECKS[spec["kind"]](run, spec)
    except KeyError as e:
        return Result(spec, False, None, None, "", f"cannot judge: the event {e} never happened "
                      "(or a required key is missing)")
    except Exception as e:  # noqa: BLE001  (a judging bug fails the assertion, never passes it)
        return Result(spec, False, None, None, "", f"cannot judge: {type(e).__name__}: {e}")
