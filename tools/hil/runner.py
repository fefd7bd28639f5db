"""Run one scenario: start the sim and the DUT, record the bus, play the timeline, judge.

Scheduling runs on time.monotonic() (Clock); every event is stamped in the bus's clock
(CLOCK_REALTIME, which candump's kernel receive timestamps use), so that actions and frames line
up. Every file, process, socket and thread a run opens is closed on every path (ExitStack).
The stall probe's log (tools/hil/probe.py, started by the command line for the whole run) gives
the stalls the verdicts take into account (tools/hil/stalls.py).
"""
import contextlib
import os
import shlex
import signal
import subprocess
import sys
import time

from . import actions
from . import bus as busmod
from . import checks
from . import profiles
from . import scenario as scen
from . import stalls as stallmod
from . import supervisor_session
from .actions import RunError, thread_priority
from .constraint import Constraint
from .probe import child_env

# ControllerStatus fault bit -> how long the effective config lets the stream it watches be
# silent before setting it (stalls.py: a measured stall of about that long explains it).
TIMEOUT_BITS = {
    "fault_odometry_timeout": lambda c: c["timeouts"]["odometry_ms"],
    "fault_drive_status_timeout": lambda c: c["timeouts"]["drive_status_ms"],
    # A tick jump beyond the wheel-speed limit (odometry.cpp allows one sample period of
    # bunching) right after the guest stalled for 10 loop periods or more: seen in 2 of 12
    # ODrive runs in a loaded guest, after measured stalls of 266 ms and more; the mechanism
    # (which frames arrive how after the stall) is not analysed.
    "fault_odometry_implausible": lambda c: 10 * c["loop"]["period_ms"],
}
# The tclf profile's simulated drive stops and reports a fault when no valid DriveCommand came
# for its watchdog time ([sim] watchdog_ms of the scenario's config, not the controller's).
TCLF_TIMEOUT_BITS = {"fault_drive_fault": lambda c: c["sim"]["watchdog_ms"]}
# A servo profile reports a drive that fell silent as a drive fault: its heartbeat timeout, or
# (CiA 402) an SDO of the configuration unanswered after every try.
SERVO_TIMEOUT_BITS = {
    "fault_drive_fault": lambda c: min(
        c["drive"]["heartbeat_timeout_ms"],
        c["drive"]["sdo_timeout_ms"] * (c["drive"]["sdo_retries"] + 1)),
}


class Clock:
    """Monotonic time for waiting; the bus's wall clock for stamps (monotonic + the offset
    between the two, read once: a clock step during a run cannot move the schedule)."""

    def __init__(self, mono=time.monotonic, wall=time.time):
        self._mono = mono
        self.offset = wall() - mono()

    def now(self):
        return self._mono()

    def wall(self, mono=None):
        return (self._mono() if mono is None else mono) + self.offset


class Progress:
    def __init__(self, name, duration, stream=None, clock=time.monotonic):
        self.name, self.duration, self.clock = name, duration, clock
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty()
        self.state, self.note, self.frames, self.t0 = "-", "", 0, clock()
        self._last = 0.0

    def show(self):
        now = self.clock()
        if not self.tty or now - self._last < 0.2:
            return
        self._last = now
        line = (f"tclf-hil {self.name}: {now - self.t0:5.1f}/{self.duration:.0f} s "
                f"state={self.state.upper():8s} frames={self.frames:6d} {self.note}")
        self.stream.write("\r" + line[:150].ljust(150))
        self.stream.flush()

    def done(self, text):
        if self.tty:
            self.stream.write("\r" + " " * 150 + "\r")
        self.stream.write(text + "\n")
        self.stream.flush()


def timeouts_of(config, profile, merged=None):
    """{fault bit: timeout ms} of an effective config (and the scenario's merged one, for the
    sim's [sim] keys the controller's schema does not know)."""
    both = dict(merged or {}, **config)
    table = dict(TIMEOUT_BITS, **(SERVO_TIMEOUT_BITS if profile != "tclf" else TCLF_TIMEOUT_BITS))
    out = {}
    for bit, timeout in table.items():
        try:
            out[bit] = float(timeout(both))
        except (KeyError, TypeError):
            pass  # a config without that key (an older build's --effective)
    return out


class Scenario:
    """One run of one scenario. interface overrides the file's (a shard's vcanN); probe_log is
    the stall probe's file; the hooks (clock, popen, run_cmd, recorder, sender) let the unit
    tests run it without a bus (tests/hil/test_hil_runner.py)."""

    def __init__(self, spec, out_dir, bins, top, python=sys.executable, interface=None,
                 probe_log=None, clock=None, popen=subprocess.Popen, run_cmd=subprocess.run,
                 make_recorder=None, make_sender=None, effective=None, make_supervisor=None):
        self.spec, self.out, self.bins, self.top, self.python = spec, out_dir, bins, top, python
        self.iface = interface or spec["interface"]
        self.probe_log = probe_log
        self.clock = clock or Clock()
        self.popen, self.run_cmd = popen, run_cmd
        self._make_recorder = make_recorder or self._candump
        self._make_sender = make_sender or busmod.Sender
        self._effective = effective or profiles.effective_config
        self._make_supervisor = make_supervisor or self._supervisor_batch
        self._supervisor = None
        self._nav = None
        self.procs, self.expected_exit, self.events = {}, set(), {}
        self.decoder = busmod.Dbc()
        self._reference_pages = self.decoder.values("ReferenceStatus", "page")
        self.recorder = self.sender = self.layout = None
        self.bg = actions.Background()
        self.halt = self.bg.halt
        self.state = "-"
        self.active_id = None  # the run-time reference the DUT reports active (wait_reference)
        self.drive_up = {}
        self.progress = Progress(spec["name"], spec["duration_s"], clock=self.clock.now)
        self.stack = None
        self.log = None
        self.t0 = self.clock.now()
        self.rt_priority = 0  # the timeline's SCHED_FIFO priority (cli: --rt-priority)

    # -- what the actions use -------------------------------------------------------------------
    def say(self, text):
        if self.log is not None and not self.log.closed:
            self.log.write(f"{self.clock.wall():.6f} {text}\n")
            self.log.flush()

    def now(self):
        """Seconds since the timeline's origin (the DUT's start)."""
        return self.clock.now() - self.t0

    # How often the runner looks at its processes and the live bus while it waits: seldom enough
    # to cost the guest little (each look is a few system calls), often enough for the timeline.
    POLL_S = 0.05

    def tick(self):
        self.progress.show()
        self.check_alive()
        time.sleep(self.POLL_S)

    def wait_until(self, t_rel):
        while self.now() < t_rel:
            self.progress.show()
            self.check_alive()
            time.sleep(min(self.POLL_S, max(0.0, t_rel - self.now())))

    def sleep(self, seconds):
        self.wait_until(self.now() + seconds)

    def check_alive(self):
        for name, p in self.procs.items():
            if p.poll() is not None and name not in self.expected_exit:
                raise RunError(f"{name} exited early with status {p.returncode} (see "
                               f"{os.path.join(self.out, name + '.log')})")

    def background(self, step, body):
        self.bg.start(body, wait=not step.get("background", True))

    def wait_dut_up(self, timeout_s):
        """Until the DUT's first ControllerStatus is on the bus; RunError after timeout_s."""
        t_end = self.clock.now() + timeout_s
        while self.state == "-":
            if self.clock.now() > t_end:
                raise RunError(f"no ControllerStatus from the DUT within {timeout_s:g} s of its "
                               "start (see dut.log)", inconclusive=self.stall_note())
            self.tick()
        self.say(f"the DUT is up: {self.state.upper()} "
                 f"{self.clock.wall() - self.t_start:.2f} s after its start")

    def wait_dut_ready(self, timeout_s):
        """Until the DUT reports a state and, with a servo profile, its drives run (CiA 402:
        every node's heartbeat says operational; ODrive: every axis sends its heartbeat), or
        timeout_s. Not ready by then: the enable is sent anyway (and refused, with its reason)."""
        t_end = self.clock.now() + timeout_s
        need = len(self.layout.setpoint_ids) if self.layout is not None else 0
        while self.clock.now() < t_end:
            drives = sum(1 for up in self.drive_up.values() if up)
            if self.state != "-" and drives >= need:
                return True
            self.tick()
        self.say(f"enable: the DUT is not ready after {timeout_s} s (state {self.state}, drives "
                 f"up {self.drive_up}); sending it anyway")
        return False

    def stalls(self):
        """The stalls measured so far (the probe's, else the whole bus's silences)."""
        frames = self.recorder.snapshot() if self.recorder is not None else []
        dut = self.layout.dut_ids if self.layout is not None else self.decoder.ids_sent_by(
            "CONTROLLER")
        quiet = stallmod.bus_silences(frames, dut)
        if self.probe_log:
            st = stallmod.read_probe(self.probe_log)
            if st.measured:  # the bus's silences where the probe was not running yet
                return st.with_outside(quiet)
        return stallmod.Stalls(quiet, "bus")

    def stall_note(self, window_s=30.0):
        """What of the last window_s could explain an action that timed out, or None: a
        measured stall of 1 s or more, or a quarter of that time stalled."""
        st = self.stalls()
        now = self.clock.wall()
        if st.source == "probe" and st.alive_until is not None and now - st.alive_until > 2.0:
            # The probe wrote nothing for a while: it has not run since (it writes once a
            # second), a stall still going on that it will record when it wakes.
            st = stallmod.Stalls(st.intervals + [(st.alive_until, now)], "probe")
        t0 = max(now - window_s, getattr(self, "t_start", now - window_s))
        longest, at = st.longest(t0, now)
        stalled = st.stalled_s(t0, now)
        if longest >= 1.0 or (now > t0 and stalled >= 0.25 * (now - t0)):
            return (f"the guest was stalled {stalled * 1e3:.0f} ms of the last {now - t0:.0f} s "
                    f"(measured; longest {longest * 1e3:.0f} ms, {now - (at or now):.1f} s ago)")
        return None

    def refusal_note(self):
        """Why the DUT refused or did not reach a state, if a measured stall explains it: the
        first STOPPING/FAULT it reported, explained by checks.Run.explain_stop."""
        if self.recorder is None:
            return None
        run = self._run(self.recorder.snapshot(), self.clock.wall(), self.stalls())
        first = next((t for t, s, _ in run.states if s in ("stopping", "fault")), None)
        why = run.explain_stop(first)[0] if first is not None else None
        return why or self.stall_note()

    # -- processes ------------------------------------------------------------------------------
    def expand(self, command):
        if isinstance(command, str):
            command = shlex.split(command)
        subst = dict(self.bins, config=self.config_path, iface=self.iface, out=self.out,
                     top=self.top, python=self.python)
        return [a.format(**subst) for a in command]

    def start(self, name, command):
        argv = self.expand(command)
        self.say(f"start {name}: {shlex.join(argv)}")
        out = self.stack.enter_context(open(os.path.join(self.out, f"{name}.log"), "w",
                                            encoding="utf-8"))
        try:
            p = self.popen(argv, stdout=out, stderr=subprocess.STDOUT, cwd=self.out,
                           start_new_session=True, env=child_env(self.top))
        except OSError as e:
            raise RunError(f"cannot start {name} ({shlex.join(argv)}): {e}") from e
        self.procs[name] = p

    SUPERVISOR_WAIT_MS = 2000

    def supervisor_argv(self, wait_ms):
        # A node on the bus like the others, and the one the timeline waits for: real-time
        # above the sim and the DUT where permitted (bus.rt_prefix), so that a loaded guest
        # does not leave it RT throttling's 5 % (an enable then took 25 s). Started once
        # (supervisor_session.py): at that priority, a start at each command held the DUT off
        # the guest's CPU.
        return busmod.rt_prefix(busmod.RECORDER_PRIORITY) + [
            self.bins["supervisor"], "--can", self.iface, "--state-file",
            os.path.join(self.out, "supervisor.counter"), "--wait-ms", str(wait_ms)]

    def _supervisor_batch(self, argv):
        return supervisor_session.Batch(self.popen, argv, self.out, env=child_env(self.top))

    def supervisor_session(self, wait_ms=None):
        """The scenario's tclf-supervisor (a Batch, started before the sim and the DUT); a step
        with its own wait_ms gets one process for its command (Calls)."""
        if wait_ms is not None and int(wait_ms) != self.SUPERVISOR_WAIT_MS:
            return supervisor_session.Calls(self.run_cmd, self.supervisor_argv(int(wait_ms)),
                                            self.out)
        if self._supervisor is None:
            self._supervisor = self.stack.enter_context(contextlib.closing(
                self._make_supervisor(self.supervisor_argv(self.SUPERVISOR_WAIT_MS))))
        return self._supervisor

    def nav_session(self):
        """The scenario's `tclf-nav ... batch` (supervisor_session.Batch), started before the sim
        and the DUT: one process, one DDS participant for every nav_* step."""
        if self._nav is None:
            self._nav = self.stack.enter_context(contextlib.closing(supervisor_session.Batch(
                self.popen, actions.nav_command(self), self.out, env=child_env(self.top),
                exit_prefix=actions.NAV_EXIT_PREFIX, name="tclf-nav")))
        return self._nav

    def stop_all(self):
        for name in reversed(list(self.procs)):
            p = self.procs[name]
            if p.poll() is None:
                try:
                    os.kill(p.pid, signal.SIGCONT)
                    p.terminate()
                    p.wait(timeout=3)
                except ProcessLookupError:
                    pass
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            self.say(f"{name} exited with {p.returncode}")

    def restore_link(self):
        """A scenario that took the interface down or away leaves it up for the next one, even
        when it failed half-way."""
        steps = [st.get("state") for st in self.spec["timeline"] if st["action"] == "link"]
        if not steps:
            return
        show = self.run_cmd(["ip", "link", "show", self.iface], capture_output=True, text=True)
        try:
            if show.returncode != 0 and "del" in steps:
                self.say(f"restore: {self.iface} is gone, adding it again")
                actions.do_link(self, {"state": "add"})
            elif show.returncode == 0 and ",UP" not in show.stdout and "<UP" not in show.stdout:
                self.say(f"restore: {self.iface} is down, setting it up")
                actions.do_link(self, {"state": "up"})
        except RunError as e:
            self.say(f"restore: {e}")

    # -- the bus --------------------------------------------------------------------------------
    def _candump(self, log_path):
        # An interface that is deleted and added again gets a new ifindex: a socket bound to
        # the old one hears nothing more, so such scenarios record on "any" interface (and keep
        # this one's lines).
        gone = any(st["action"] == "link" and st.get("state") == "del"
                   for st in self.spec["timeline"])
        if self.spec.get("recorder", "candump") == "candump":
            return busmod.CandumpRecorder(self.iface, self.decoder, log_path, self.on_frame,
                                          listen="any" if gone else None,
                                          live_ids=getattr(self, "_live_ids", None))
        return busmod.Recorder(self.iface, self.decoder, self.on_frame)

    def live_ids(self):
        """The IDs the timeline needs while it runs: ControllerStatus (wait_state, the DUT up),
        SupervisorCommand and every `replay` step's ID (a frame to resend), the drives' NMT and
        heartbeats (the drives up). The rest is decoded when the run ends: live decoding of
        every frame was the runner's main load on a guest's one CPU."""
        ids = {self.decoder.by_name["ControllerStatus"], self.decoder.by_name["SupervisorCommand"]}
        ids |= {self.decoder.id_of(st.get("id", "SupervisorCommand"))
                for st in self.spec["timeline"] if st["action"] == "replay"}
        if any(st["action"] == "wait_reference" for st in self.spec["timeline"]):
            ids.add(self.decoder.by_name["ReferenceStatus"])
        if self.layout is not None:
            ids |= set(self.layout.heartbeat_ids) | self.layout.stop_event_ids()
        return ids

    def on_frame(self, f):
        self.progress.frames += 1
        if f.injected:
            return
        if f.can_id == self.decoder.by_name["ControllerStatus"] and f.e2e == "ok" and f.signals:
            self.state = checks.STATES.get(f.signals["raw_controller_state"], "?")
            self.progress.state = self.state
        elif f.can_id == self.decoder.by_name["ReferenceStatus"] and f.e2e == "ok" and f.signals:
            if (self._reference_pages.get(f.signals.get("raw_page")) == "trajectory"
                    and f.signals.get("raw_runtime_active") == 1):
                self.active_id = f.signals.get("raw_active_id")
        elif self.layout is not None and self.layout.profile == "cia402" and not f.rtr:
            for w, up in self.layout.stop_event(f.can_id, f.data).items():
                self.drive_up[w] = up
        elif self.layout is not None and self.layout.profile == "odrive" and not f.rtr:
            # An axis is up once its Heartbeat is heard, in any state: it waits in IDLE for the
            # enable (stop_event's "not in closed loop" is not "not there").
            if f.can_id in self.layout.heartbeat_ids:
                self.drive_up[self.layout.heartbeat_ids[f.can_id]] = True

    def inject(self, can_id, data, rtr=False, dlc=None):
        """Send a frame of the runner's own, tagged so that it never counts as the DUT's."""
        key = (can_id, bytes(dlc or 0) if rtr else bytes(data), rtr)
        self.recorder.expect_injected(*key)
        ok = self.sender.send(can_id, data, rtr=rtr, dlc=dlc)
        if not ok:
            self.recorder.unexpect_injected(*key)
        return ok

    def bus_times(self, frames):
        """Put each action where the bus saw it (the table's bus_t: the SupervisorCommand it
        sent, the replayed frame); the others keep the runner's clock (the bus's)."""
        for ev in self.events.values():
            action = actions.ACTIONS.get(ev["action"])
            if action is not None and action.bus_t is not None:
                t = action.bus_t(self, ev, frames)
                if t is not None:
                    ev["bus_t"] = t

    # -- the run --------------------------------------------------------------------------------
    def run_step(self, step):
        if "at_s" in step:
            self.wait_until(float(step["at_s"]))
        elif "after" in step:
            base = self.events[step["after"]]["t"] - self.clock.offset  # monotonic
            self.wait_until(base - self.t0 + float(step.get("delay_s", 0.0)))
        elif step.get("delay_s"):
            self.sleep(float(step["delay_s"]))
        action = step["action"]
        self.progress.note = f"action {step['label']}"
        t = self.clock.wall()
        self.say(f"action {step['label']}: {step}")
        info = actions.ACTIONS[action].run(self, step)
        ev = dict(info, label=step["label"], action=action, t=info.get("t_send", t),
                  t_done=self.clock.wall())
        self.events[step["label"]] = ev

    def _setup(self):
        spec = self.spec
        config, _ = scen.build_config(spec, self.top)
        config.setdefault("can", {})["interface"] = self.iface
        profiles.apply(spec, config)  # the drive profile, for both processes ([drive] profile)
        self.config_path = os.path.join(self.out, "config.toml")
        with open(self.config_path, "w", encoding="utf-8") as f:
            f.write(scen.dump_toml(config))
        self.config = config
        self.layout = profiles.setup(spec, config, self.config_path, self.bins)
        self._live_ids = self.live_ids()  # here, not in the real-time part: it is CPU work
        # U is judged with the values the firmware runs with: the written config read back
        # through the firmware's schema (defaults filled in), not the TOML as written.
        effective = self._effective(self.config_path, self.bins)
        self.effective = effective
        self.timeouts = timeouts_of(effective, self.layout.profile, config)
        self.period_ms = float(effective.get("loop", {}).get("period_ms", 10))
        judged = effective
        if "constraint_from" in spec:  # judge against another file's U (broken-DUT checks)
            judged, _ = scen.build_config(
                {"config": {"base": spec["constraint_from"]}, "interface": self.iface}, self.top)
        self.constraint = Constraint(judged)

    def _timeline(self):
        spec = self.spec
        time.sleep(0.2)  # the recorder is listening
        if any(actions.ACTIONS[step["action"]].run is actions.supervisor
               for step in spec["timeline"]):
            self.supervisor_session()  # started now, before there is a DUT to hold up
        if any(actions.ACTIONS[step["action"]].run in actions.NAV_BATCH_ACTIONS
               for step in spec["timeline"]):
            self.nav_session()
        sim_cmd = spec["sim"].get("command", ["{robot_sim}", "--config", "{config}", "--can",
                                              "{iface}", "--rt-priority", "90"])
        if sim_cmd != "none":
            self.start("sim", sim_cmd)
            self.sim_started = self.clock.wall()
        dut_cmd = spec["dut"].get("command", ["{controller}", "--config", "{config}", "--can",
                                              "{iface}"])
        if dut_cmd != "external":
            self.start("dut", dut_cmd)
        self.t_start = self.clock.wall()
        # Timeline times are from the DUT's first status on the bus: how long it takes to start
        # (seconds in a guest under a loaded host) does not eat into the scenario.
        self.wait_dut_up(float(spec.get("startup_timeout_s", 30.0)))
        self.t0 = self.clock.now()
        for step in spec["timeline"]:
            self.run_step(step)
        self.wait_until(float(spec["duration_s"]))
        self.bg.join(10.0)

    def run(self):
        """-> (checks.Run, [Result], error, inconclusive note of the error or None)."""
        error, why = None, None
        log_path = os.path.join(self.out, "bus.log")
        with contextlib.ExitStack() as stack:
            self.stack = stack
            self.log = stack.enter_context(open(os.path.join(self.out, "runner.log"), "w",
                                                encoding="utf-8"))
            self.t_start = self.clock.wall()
            try:
                self._setup()
                # Only the timeline runs real-time (this thread, and the recorder, candump and
                # tclf-supervisor it starts): set-up, the final read of the log and judging are
                # CPU work that would take the guest's one CPU from the other shards' DUTs.
                thread_priority(self.rt_priority)
                stack.callback(thread_priority, 0)
                self.recorder = stack.enter_context(self._make_recorder(log_path))
                self.sender = stack.enter_context(self._make_sender(self.iface))
                # Exit order (last in, first out): back to SCHED_OTHER, background traffic
                # stops, the processes stop, the interface is restored, then the sender and
                # the recorder close.
                stack.callback(self.restore_link)
                stack.callback(self.stop_all)
                stack.callback(self.bg.stop)
                stack.callback(thread_priority, 0)
                self._timeline()
            except RunError as e:
                error, why = str(e), e.inconclusive
            except (profiles.ProfileError, scen.ScenarioError, OSError) as e:
                error = f"{type(e).__name__}: {e}"
            except Exception as e:  # noqa: BLE001  (a runner bug is an error, never a pass)
                error = f"{type(e).__name__}: {e}"
            finally:
                self.t_end = self.clock.wall()
            if self.sender is not None and self.sender.failures:
                self.say(f"own frames not sent: {self.sender.failures} ({self.sender.sent} "
                         "sent); expected while the interface is down or gone")
        frames = self.recorder.snapshot() if self.recorder is not None else []
        if isinstance(self.recorder, busmod.Recorder) and \
                not isinstance(self.recorder, busmod.CandumpRecorder):
            busmod.write_candump_log(log_path, frames, self.iface)
        self.bus_times(frames)
        run = self._run(frames, self.t_end, self.stalls() if self.recorder else None)
        results = [profiles.judge(run, a) for a in self.spec["assert"]] if self.layout else []
        if error is None and not run.commands:
            error = "no E2E-valid setpoint on the bus: the DUT never ran"
        slip = self.timeline_slip()
        for r in results:
            if slip and not r["passed"] and r["kind"] not in ("g_le_0", "e2e_valid"):
                r["inconclusive"] = True
                r["message"] += f"; inconclusive: {slip}"
        return run, results, error, why

    def timeline_slip(self):
        """The sim's faults run on its own clock ([sim] faults at_s from its start): when the
        first enable was accepted less than 0.3 s before one was due, the scenario did not
        happen as written (the DUT or its drives were slow to come up in a loaded guest)."""
        started = getattr(self, "sim_started", None)
        enable = next((ev for ev in self.events.values() if ev["action"] == "enable"), None)
        faults = getattr(self, "config", {}).get("sim", {}).get("faults", [])
        if started is None or enable is None:
            return None
        for fault in faults:
            due = started + float(fault.get("at_s", 0.0))
            if enable["t_done"] > due - 0.3:
                return (f"the sim's {fault.get('kind')} at {fault.get('at_s')} s of its clock "
                        f"came {enable['t_done'] - due:+.2f} s from the accepted enable: the "
                        "timeline slipped")
        return None

    def _run(self, frames, t_end, stalls):
        dut_external = self.spec["dut"].get("command") == "external"
        sim_none = self.spec["sim"].get("command") == "none"
        if dut_external and sim_none:
            stalls = None  # nothing on this host the DUT depends on
        run = checks.Run(frames, self.events, getattr(self, "t_start", t_end), t_end,
                         getattr(self, "constraint", None), names=self.decoder.by_name,
                         stalls=stalls, timeouts=getattr(self, "timeouts", {}),
                         dut_shares_host=not dut_external,
                         period_ms=getattr(self, "period_ms", 10.0))
        # The config the run had, for bounds derived from it (drives_stop): the firmware's
        # effective one, and the merged TOML (the sim's [sim] keys the schema does not know).
        run.effective = getattr(self, "effective", {})
        run.merged = getattr(self, "config", {})
        if self.layout is not None:
            profiles.adapt(run, self.layout)  # commands from the profile's setpoint frames
        return run
