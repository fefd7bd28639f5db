"""How the timeline's supervisor actions reach tclf-supervisor, and its nav_* actions tclf-nav.

Batch, the runner's way: one `tclf-supervisor ... batch` process for the whole scenario, started
before the sim and the DUT, one stdin line per command. Starting a program inside the guest
takes it 100 ms and more of the guest's one CPU (300 ms with the host loaded), and the
supervisor runs above the DUT and the sim: a process started at each enable held the DUT and
its odometry off the CPU long enough for the odometry E2E check to time out, and the enable
that came right after was refused (odometry not yet healthy again), on every retry.

Calls: one tclf-supervisor process per command, as a person at a shell does; for a step with
its own wait_ms, and for the unit tests' fake commands.

tclf-nav takes the same way (`tclf-nav ... batch`, one participant for the scenario): a
tclf-nav started for a request stalled the guest for 300-700 ms while it loaded and joined DDS,
long enough for the odometry timeout to stop the chair just as an appended leg was due.
"""
import queue
import subprocess
import threading

EXIT_PREFIX = "tclf-supervisor: exit "


class Calls:
    def __init__(self, run_cmd, argv, cwd):
        self.run_cmd, self.argv, self.cwd = run_cmd, list(argv), cwd

    def command(self, words, timeout):
        """-> (exit status, output). Raises subprocess.TimeoutExpired."""
        p = self.run_cmd(self.argv + list(words), cwd=self.cwd, capture_output=True, text=True,
                         timeout=timeout)
        return p.returncode, (p.stdout + p.stderr).strip()

    def close(self):
        pass


class Batch:
    def __init__(self, popen, argv, cwd, env=None, exit_prefix=EXIT_PREFIX,
                 name="tclf-supervisor"):
        self.exit_prefix, self.name = exit_prefix, name
        self.argv = list(argv) + ["batch"]
        self.p = popen(self.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True, bufsize=1, cwd=cwd, env=env)
        self.lines = queue.Queue()
        self.reader = threading.Thread(target=self._read, name=f"{name}-batch", daemon=True)
        self.reader.start()

    def _read(self):
        for line in self.p.stdout:
            self.lines.put(line.rstrip("\n"))
        self.lines.put(None)  # end of output: the process ended

    def command(self, words, timeout):
        """-> (exit status, output) of one command. Raises subprocess.TimeoutExpired when its
        answer does not come within timeout s, RuntimeError when the process has ended."""
        try:
            self.p.stdin.write(" ".join(words) + "\n")
            self.p.stdin.flush()
        except (BrokenPipeError, ValueError) as e:
            raise RuntimeError(f"{self.name} batch ended (exit {self.p.poll()})") from e
        text = []
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                raise subprocess.TimeoutExpired(self.argv, timeout) from None
            if line is None:
                raise RuntimeError(f"{self.name} batch ended (exit {self.p.wait()}): "
                                   + " / ".join(text))
            if line.startswith(self.exit_prefix):
                return int(line[len(self.exit_prefix):]), "\n".join(text).strip()
            text.append(line)

    def close(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.close()  # end of input: it exits 0
                self.p.wait(timeout=5)
            except (OSError, subprocess.TimeoutExpired):
                self.p.kill()
                self.p.wait()
        self.reader.join(timeout=5)
        if self.p.stdout is not None:
            self.p.stdout.close()
