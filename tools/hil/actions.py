"""The timeline's actions: one table, ACTIONS, from the name a scenario file uses to the function
that does it and the step keys it reads (tools/hil/scenario.py checks scenario files against the
same table, tools/hil/README.md documents it).

Each action's function is f(sc, step) -> info (a dict stored with the event in results.json;
t_send, when given, is the event's time: when its frame went out); sc is the running
runner.Scenario (its clock, sender, recorder, processes, log). An action that cannot be done
raises RunError: the scenario could not run, which is an error, never a pass.
"""
import json
import os
import random
import shlex
import signal
import subprocess
import threading
from typing import Callable, NamedTuple

from . import checks


class RunError(Exception):
    """The scenario could not run (an error, never a pass). inconclusive: a measured stall of
    the host explains it (the runner then runs the scenario once more)."""

    def __init__(self, text, inconclusive=None):
        super().__init__(text)
        self.inconclusive = inconclusive


def thread_priority(priority):
    """The calling thread (Linux: pid 0 is the thread) SCHED_FIFO `priority` when permitted,
    SCHED_OTHER for 0. Threads and processes started from it inherit it. The timeline runs above
    the guest's sim (90) and DUT (80): when a loaded host makes each of their cycles longer than
    its period they run back to back on the guest's one CPU, and a runner below them got nothing
    (a SCHED_OTHER one RT throttling's 5 %: an enable took 25 s, candump's buffer overflowed)."""
    try:
        if priority <= 0:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        else:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (OSError, AttributeError):
        return False


SIGNALS = {"STOP": signal.SIGSTOP, "CONT": signal.SIGCONT, "KILL": signal.SIGKILL,
           "TERM": signal.SIGTERM, "INT": signal.SIGINT}
# A scenario's supervisor verb (tclf-supervisor's) -> the SupervisorCommand action value it
# sends (the DBC's VAL_ name).
SUPERVISOR_ACTIONS = {"enable": "enable", "disable": "disable", "estop": "estop",
                      "reset": "fault_reset", "select": "select_trajectory"}
# tclf-supervisor's exit status (tools/supervisor/src/main.cpp).
SUPERVISOR_REFUSED, SUPERVISOR_NO_STATUS = 3, 4


def supervisor(sc, step):
    """enable, disable, estop, reset, select through tclf-supervisor (the challenge handshake),
    the scenario's one batch process (sc.supervisor_session, supervisor_session.py). retries
    (enable: 5), retry_s, expect_exit, required, wait_ms. An enable waits first until the DUT is
    up (sc.wait_dut_ready: it reports a state, and with a servo profile its drives are
    operational on the bus), so that the tries are not spent on a DUT still starting."""
    action = step["action"]
    words = [action] + ([str(step["index"])] if action == "select" else [])
    session = sc.supervisor_session(step.get("wait_ms"))
    tries = int(step.get("retries", 5 if action == "enable" else 1))
    want = step.get("expect_exit", 0)
    if action == "enable" and want == 0:
        sc.wait_dut_ready(float(step.get("ready_timeout_s", 10.0)))
    rc, text = None, ""
    for attempt in range(tries):
        try:
            rc, text = session.command(words, timeout=30)
        except subprocess.TimeoutExpired as e:
            raise RunError(f"tclf-supervisor {action} did not finish within 30 s: the guest is "
                           "too slow to run anything", inconclusive=sc.stall_note()) from e
        except RuntimeError as e:
            raise RunError(str(e)) from e
        sc.say(f"supervisor {action} attempt {attempt + 1}: exit {rc}: {text}")
        if rc == want:
            break
        sc.sleep(float(step.get("retry_s", 0.5)))
    if rc != want and step.get("required", True):
        raise RunError(f"tclf-supervisor {action}: exit status {rc} after {tries} tries (wanted "
                       f"{want}); last: {text.splitlines()[-1] if text else '(no output)'}",
                       inconclusive=sc.refusal_note())
    return {"exit": rc, "dbc_action": SUPERVISOR_ACTIONS[action]}


def do_signal(sc, step):
    """signal: SIGSTOP/CONT/KILL/TERM/INT to `target` (sim or dut)."""
    target = step.get("target", "sim")
    sig = SIGNALS[step["signal"].upper().removeprefix("SIG")]
    p = sc.procs.get(target)
    if p is None:
        raise RunError(f"signal: no process {target!r} (have {sorted(sc.procs)})")
    if sig in (signal.SIGKILL, signal.SIGTERM, signal.SIGINT):
        sc.expected_exit.add(target)
    os.kill(p.pid, sig)
    return {"target": target, "signal": step["signal"]}


def do_link(sc, step):
    """link: down/up (ip link set IFACE down|up); del/add: the interface goes away and comes
    back (a USB adapter unplugged); add re-creates a vcan (type = "vcan") and sets it up, and the
    runner's own sender opens a new socket on it."""
    state = step["state"]
    if state in ("down", "up"):
        argvs = [["ip", "link", "set", sc.iface, state]]
    elif state == "del":
        argvs = [["ip", "link", "del", sc.iface]]
    elif state == "add":
        argvs = [["ip", "link", "add", "dev", sc.iface, "type", step.get("type", "vcan")],
                 ["ip", "link", "set", sc.iface, "up"]]
    else:
        raise RunError(f"link: state = {state!r}; use down, up, del or add")
    for argv in argvs:
        p = sc.run_cmd(argv, capture_output=True, text=True)
        sc.say(f"{shlex.join(argv)}: exit {p.returncode} {(p.stdout + p.stderr).strip()}")
        if p.returncode != 0:
            raise RunError(f"{shlex.join(argv)} failed with {p.returncode} (the runner must own "
                           "the interface: root, vcan or a local adapter)")
    if state in ("add", "up") and sc.sender is not None:
        sc.sender.reopen()
    return {"state": state}


def traffic(sc, step):
    """garbage, malformed and flood: frames on an ID at a rate for a duration (or `count` of
    them), in the background (background = false: wait for it). Sends that fail (the link is
    down) are counted, not raised."""
    kind = step["action"]
    can_id = sc.decoder.id_of(step["id"])
    rate = float(step.get("rate_hz", 1000 if kind == "flood" else 20))
    duration = float(step.get("duration_s", 1.0))
    count = int(step.get("count", max(1, round(rate * duration))))
    rng = random.Random(step.get("seed", 1))
    form = step.get("form", "random" if kind == "garbage" else "dlc")
    fixed = bytes.fromhex(step["data"]) if "data" in step else None
    counter = sc.decoder.messages.get(can_id, {}).get("signals", [])
    counter = next((s for s in counter if s["name"] == "alive_counter"), None)
    sent = {"n": 0, "failed": 0}

    def frame(i):
        if kind == "malformed":
            if form == "rtr":
                return b"", True, int(step.get("dlc", 8))
            n = int(step.get("dlc", 4))
            return bytes(rng.randrange(256) for _ in range(n)), False, n
        if fixed is not None:
            return fixed, False, len(fixed)
        data = bytearray(rng.randrange(256) for _ in range(8))
        if form == "bad_crc" and counter is not None:
            # A plausible frame: a fresh alive counter (the DBC's signal), a wrong CRC.
            bits = int.from_bytes(data, "little")
            mask = ((1 << counter["length"]) - 1) << counter["start"]
            bits = (bits & ~mask) | ((i % (int(counter["maximum"]) + 1)) << counter["start"])
            data = bytearray(bits.to_bytes(8, "little"))
        return bytes(data), False, 8

    def body():
        # At normal priority, whatever the timeline's: a 1 kHz flood at the timeline's SCHED_FIFO
        # 95 took the guest's one CPU from the DUT it was meant to load (16 cycles in 8 s).
        thread_priority(0)
        period = 1.0 / rate if rate > 0 else 0.0
        t_next = sc.clock.now()
        # For its duration, not until `count` frames are out: a guest that cannot send at the
        # rate sent a 3 s flood for 7.5 s, past the window its checks judge.
        t_end = t_next + duration if "count" not in step else float("inf")
        for i in range(count):
            if sc.halt.is_set() or sc.clock.now() >= t_end:
                break
            data, rtr, dlc = frame(i)
            if sc.inject(can_id, data, rtr=rtr, dlc=dlc):
                sent["n"] += 1
            else:
                sent["failed"] += 1
            t_next += period
            sc.halt.wait(max(0.0, t_next - sc.clock.now()))

    sc.background(step, body)
    return {"id": can_id, "rate_hz": rate, "count": count, "form": form, "sent": sent}


def do_replay(sc, step):
    """replay: resend, unchanged, a frame recorded earlier in this run (default: the last one on
    the ID; `match` = signal values, by DBC value name or number; which = first | last)."""
    can_id = sc.decoder.id_of(step.get("id", "SupervisorCommand"))
    match = step.get("match", {})
    values = sc.decoder.messages.get(can_id, {}).get("values", {})

    def matches(f):
        return all(f.signals.get(k) == v or values.get(k, {}).get(f.signals.get("raw_" + k)) == v
                   for k, v in match.items())
    frames = [f for f in sc.recorder.snapshot() if f.can_id == can_id and matches(f)]
    if not frames:
        raise RunError(f"replay: no frame on 0x{can_id:03X} matching {match} recorded yet")
    f = frames[0] if step.get("which", "last") == "first" else frames[-1]
    t_send = sc.clock.wall()
    ok = sc.inject(can_id, f.data)
    return {"id": can_id, "data": f.data.hex(), "recorded_t": f.t, "t_send": t_send, "sent": ok}


def wait_state(sc, step):
    """wait_state: until the DUT reports `state` (timeout_s; a timeout is an error, or
    inconclusive when a measured stall explains it)."""
    want = step["state"]
    timeout = float(step.get("timeout_s", 10))
    t_end = sc.clock.now() + timeout
    while sc.clock.now() < t_end:
        if sc.state == want:
            return {"state": want}
        sc.tick()
    raise RunError(f"wait_state: {want.upper()} not reported within {timeout} s (last: "
                   f"{sc.state})", inconclusive=sc.refusal_note())


def sleep(sc, step):
    """sleep: `seconds` (default 1)."""
    sc.wait_until(sc.now() + float(step.get("seconds", 1.0)))
    return {}


def mark(sc, step):
    """mark: only a label (a window's start or end)."""
    return {}


# tclf-nav's exit statuses (tools/nav/src/main.cpp), and the line its batch ends a command with.
NAV_ACCEPTED, NAV_REFUSED = 0, 3
NAV_EXIT_PREFIX = "tclf-nav: exit "


def nav_command(sc, *args):
    """tclf-nav (beside the controller's binary) with the scenario's merged config, and the
    environment the DUT has for DDS: the CYCLONEDDS_URI=... its [dut] command sets through env,
    if it sets one (else the transport's own default, loopback only, on both sides)."""
    nav = os.path.join(os.path.dirname(sc.bins["controller"]), "tclf-nav")
    dut = sc.spec["dut"].get("command") or []
    uri = [a for a in sc.expand(dut) if a.startswith("CYCLONEDDS_URI=")] if dut else []
    return ["env", *uri[:1], nav, "--config", sc.config_path, *args]


def _nav_run(sc, words, timeout_s):
    """One command line of the scenario's tclf-nav batch (sc.nav_session): (exit, output)."""
    try:
        rc, out = sc.nav_session().command(words, timeout=timeout_s + 30)
    except subprocess.TimeoutExpired as e:
        raise RunError(f"tclf-nav {shlex.join(words)} did not finish",
                       inconclusive=sc.stall_note()) from e
    except RuntimeError as e:
        raise RunError(str(e), inconclusive=sc.stall_note()) from e
    sc.say(f"tclf-nav {shlex.join(words)}: exit {rc}: {out}")
    if rc not in (NAV_ACCEPTED, NAV_REFUSED):
        raise RunError(f"tclf-nav exited {rc}: {out} (DDS on the guest's loopback: lo up? "
                       "[ros2] mode = \"on\"?)", inconclusive=sc.stall_note())
    return rc, out


def nav_path(sc, step):
    """nav_path: a path through tclf-nav send-path, `points` ([t, x, y(, theta)] timed, [x, y]
    untimed; written to the results folder as CSV) or `file` (from the repository's top); the
    answer (accepted or refused, request_seq, trajectory_id, reason) is kept with the event for
    the record, and judged from the bus by reference_request."""
    timeout_s = float(step.get("timeout_s", 5.0))
    if "points" in step:
        rows = step["points"]
        width = len(rows[0]) if rows else 0
        header = {2: "x,y", 3: "t,x,y", 4: "t,x,y,theta"}.get(width)
        if header is None or any(len(r) != width for r in rows):
            raise RunError(f"nav_path: points of 2 (x, y), 3 (t, x, y) or 4 (t, x, y, theta) "
                           f"numbers each, all alike; got {rows!r}")
        path = os.path.join(sc.out, f"{step['label']}.csv".replace("#", "_"))
        with open(path, "w", encoding="ascii") as f:
            f.write(header + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n"
                                            for r in rows))
    elif "file" in step:
        path = os.path.join(sc.top, step["file"])
    else:
        raise RunError("nav_path: needs points or file")
    append = ["--append"] if step.get("append", False) else []
    return _nav_request(sc, "send-path", *append, path, timeout_s=timeout_s)


def nav_cancel(sc, step):
    """nav_cancel: tclf-nav cancel (an empty Path): the running reference slows to a stop along
    its path. Its answer is kept as nav_path's, and judged from the bus by reference_request."""
    return _nav_request(sc, "cancel", timeout_s=float(step.get("timeout_s", 5.0)))


def _nav_request(sc, command, *args, timeout_s):
    rc, out = _nav_run(sc, ["--timeout-s", str(timeout_s), "--json", command, *args], timeout_s)
    answer = json.loads([line for line in out.splitlines() if line.startswith("{")][-1])
    return {"exit": rc, "accepted": answer["accepted"], "request_seq": answer["request_seq"],
            "trajectory_id": answer["trajectory_id"], "reason": answer["reason"],
            "reason_code": answer["reason_code"], "message": answer["message"]}


def wait_reference(sc, step):
    """wait_reference: until the DUT reports the run-time reference `active_id` (the `after`
    step's trajectory_id if not given) active on the bus (ReferenceStatus): e.g. an appended
    leg taking over at its join (timeout_s; a timeout is an error, or inconclusive when a
    measured stall explains it)."""
    want = step.get("active_id")
    if want is None:
        want = sc.events.get(step.get("after"), {}).get("trajectory_id")
    if want is None:
        raise RunError("wait_reference: needs active_id, or after = a nav_path step")
    timeout = float(step.get("timeout_s", 10))
    t_end = sc.clock.now() + timeout
    while sc.clock.now() < t_end:
        if sc.active_id == int(want):
            return {"active_id": int(want)}
        sc.tick()
    raise RunError(f"wait_reference: run-time reference {want} not reported active within "
                   f"{timeout} s (last: {sc.active_id})", inconclusive=sc.stall_note())


def nav_pose(sc, step):
    """nav_pose: the chair's map pose (x, y, theta) as a correction through tclf-nav pose, in
    the form the config's ros2.correction_source takes; cov_xy, cov_theta its variances."""
    timeout_s = float(step.get("timeout_s", 5.0))
    args = ["--timeout-s", str(timeout_s)]
    for key, option in (("cov_xy", "--cov-xy"), ("cov_theta", "--cov-theta")):
        if key in step:
            args += [option, str(float(step[key]))]
    words = [*args, "pose", "--", *(str(float(step[k])) for k in ("x", "y", "theta"))]
    rc, out = _nav_run(sc, words, timeout_s)
    return {"exit": rc, "sent": out}


def nav_watch(sc, step):
    """nav_watch: tclf-nav watch in the background for `seconds` (default: to the scenario's
    end), its JSON lines in NAME.log of the results folder, for dds_watch."""
    name = step["label"].replace("#", "_")
    seconds = float(step.get("seconds", max(1.0, float(sc.spec["duration_s"]) - sc.now())))
    sc.start(name, nav_command(sc, "--timeout-s", f"{seconds:.1f}", "watch"))
    sc.expected_exit.add(name)
    return {"log": os.path.join(sc.out, name + ".log"), "seconds": seconds}


def supervisor_bus_t(sc, ev, frames):
    """Where the bus saw a supervisor action: its last E2E-valid SupervisorCommand with that
    action value between the action's start and 0.1 s after its end (the try that counted)."""
    sup = sc.decoder.by_name["SupervisorCommand"]
    names = sc.decoder.values("SupervisorCommand", "action")
    want, t = SUPERVISOR_ACTIONS[ev["action"]], None
    for f in frames:
        if (f.can_id == sup and not f.injected and f.e2e == "ok"
                and ev["t"] - 0.01 <= f.t <= ev["t_done"] + 0.1
                and names.get(f.signals.get("raw_action")) == want):
            t = f.t
    return t


def replay_bus_t(sc, ev, frames):
    """Where the bus saw a replayed frame: by content and time (the copy is byte for byte the
    recorded frame, and the original lies before the action; the injected mark is the live
    follower's, which may not have seen it, and the record is the candump log)."""
    return next((f.t for f in frames if f.can_id == ev["id"] and f.data.hex() == ev["data"]
                 and f.t >= ev["t"] - 0.01), None)


class Action(NamedTuple):
    """One timeline action: run(sc, step) -> info; keys: the step keys it reads beyond
    STEP_KEYS, each with what it means and its default (scenario.load refuses any other key,
    tools/hil/README.md documents each, tests/hil/test_hil_runner.py checks that); required:
    the keys it cannot do without; bus_t(sc, event, frames): where the bus saw it, or None
    (then the event keeps the runner's time)."""
    run: Callable
    keys: dict
    required: tuple = ()
    bus_t: Callable | None = None


# What every step may have: when it runs (runner.Scenario.run_step) and its name.
STEP_KEYS = {
    "action": "the action's name (a key of ACTIONS)",
    "label": "its name for after/until and in results.json (default ACTION#INDEX)",
    "at_s": "run at this time of the timeline (s from the DUT's first ControllerStatus)",
    "after": "run after the start of the step with this label, delay_s later",
    "delay_s": "with after: the delay; alone: wait this long after the previous step",
}
_SUPERVISOR_KEYS = {
    "retries": "tries until tclf-supervisor exits with expect_exit (enable 5, else 1)",
    "retry_s": "pause between tries (0.5)",
    "expect_exit": "the exit status wanted (0; 3 refused, 4 no status)",
    "required": "false: another exit status after every try is no error (true)",
    "wait_ms": "tclf-supervisor --wait-ms: how long it waits for the DUT's answer (2000)",
}
_TRAFFIC_KEYS = {
    "id": "the frames' ID: a DBC message name or a number",
    "rate_hz": "frames per second (flood 1000, else 20)",
    "duration_s": "how long (1)",
    "count": "how many frames in all (rate_hz * duration_s)",
    "seed": "the random payloads' seed (1)",
    "background": "false: the timeline waits until the traffic is done (true)",
}
# The actions that talk through the scenario's one tclf-nav batch (runner.nav_session).
NAV_BATCH_ACTIONS = (nav_path, nav_cancel, nav_pose)
ACTIONS = {
    "enable": Action(supervisor, dict(_SUPERVISOR_KEYS, ready_timeout_s=(
        "wait up to this long first for the DUT to report a state and its drives to be up "
        "(10)")), bus_t=supervisor_bus_t),
    "disable": Action(supervisor, _SUPERVISOR_KEYS, bus_t=supervisor_bus_t),
    "estop": Action(supervisor, _SUPERVISOR_KEYS, bus_t=supervisor_bus_t),
    "reset": Action(supervisor, _SUPERVISOR_KEYS, bus_t=supervisor_bus_t),
    "select": Action(supervisor, dict(_SUPERVISOR_KEYS, index="the trajectory to select"),
                     ("index",), bus_t=supervisor_bus_t),
    "signal": Action(do_signal, {"target": "sim or dut (sim)",
                                 "signal": "STOP, CONT, KILL, TERM or INT"}, ("signal",)),
    "link": Action(do_link, {"state": "down, up, del or add",
                             "type": "the link type add creates (vcan)"}, ("state",)),
    "garbage": Action(traffic, dict(_TRAFFIC_KEYS, form="random or bad_crc (random)",
                                    data="hex bytes: every frame this payload"), ("id",)),
    "malformed": Action(traffic, dict(_TRAFFIC_KEYS, form="dlc or rtr (dlc)",
                                      dlc="the frames' length (dlc 4, rtr 8)"), ("id",)),
    "flood": Action(traffic, dict(_TRAFFIC_KEYS, data="hex bytes: every frame this payload "
                                  "(default random)"), ("id",)),
    "replay": Action(do_replay, {"id": "a DBC message name or a number (SupervisorCommand)",
                                 "match": "signal values the frame must have, by DBC value "
                                 "name or number",
                                 "which": "first or last matching frame (last)"},
                     bus_t=replay_bus_t),
    "wait_state": Action(wait_state, {"state": "the state to wait for",
                                      "timeout_s": "a timeout is an error (10)"}, ("state",)),
    "sleep": Action(sleep, {"seconds": "how long (1)"}),
    "nav_path": Action(nav_path, {"points": "[t, x, y(, theta)] timed or [x, y] untimed, m, s, "
                                            "rad in the map frame",
                                  "file": "a CSV or JSON path file from the repository's top",
                                  "append": "true: continue the running reference (tclf-nav "
                                            "--append), not replace it (false)",
                                  "timeout_s": "tclf-nav --timeout-s (5)"}),
    "nav_cancel": Action(nav_cancel, {"timeout_s": "tclf-nav --timeout-s (5)"}),
    "wait_reference": Action(wait_reference, {
        "active_id": "the trajectory id to wait for (the after step's trajectory_id)",
        "timeout_s": "a timeout is an error (10)"}),
    "nav_pose": Action(nav_pose, {"x": "m in the map frame", "y": "m", "theta": "rad",
                                  "cov_xy": "variance of x and y, m² (tclf-nav's 0.0025)",
                                  "cov_theta": "variance of the heading, rad² (0.0025)",
                                  "timeout_s": "tclf-nav --timeout-s (5)"},
                       ("x", "y", "theta")),
    "nav_watch": Action(nav_watch, {"seconds": "how long (to the scenario's end)"}),
    "mark": Action(mark, {}),
}


def step_problems(step):
    """What is wrong with one timeline step for ACTIONS: [] when nothing."""
    action = ACTIONS.get(step.get("action"))
    if action is None:
        return [f"action = {step.get('action')!r}; known: {', '.join(sorted(ACTIONS))}"]
    known = set(STEP_KEYS) | set(action.keys)
    problems = [f"{step['action']}: unknown key {k!r}; known: {', '.join(sorted(known))}"
                for k in step if k not in known]
    problems += [f"{step['action']}: needs {k!r}" for k in action.required if k not in step]
    return problems


def state_name(raw):
    return checks.STATES.get(raw, "?")


class Background:
    """The background actions' threads; stopped (halt) and joined before the sender closes."""

    def __init__(self):
        self.halt = threading.Event()
        self.threads = []

    def start(self, body, wait):
        th = threading.Thread(target=body, daemon=True)
        th.start()
        self.threads.append(th)
        if wait:
            th.join()

    def join(self, timeout_s):
        for th in self.threads:
            th.join(timeout=timeout_s)

    def stop(self):
        self.halt.set()
        self.join(5.0)
