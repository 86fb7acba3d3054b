"""A local sweep's members forked from the process that checked their pipelines.

A member run in a fresh interpreter spends its first 1.4 s or so on what the
check has just done: the interpreter, numba, the plugins, trimesh, the
kernels from numba's cache. That was about a third of a C1 fast member, and
it is the part that runs worst two at a time: two such starts at once ran
1.80x as fast as one, a member started as a process 1.87x, a forked one 1.95x
(benchmarks/member_start.py; docs/ensembles.md has every run). So a
local sweep keeps its check process after the verdict, as the parent of its
members: ``python -P -m packbed.sweep.forkserver`` runs the check exactly as
``packbed sweep --check`` does, then forks one child per member, which calls
the same ``packbed run`` command line in a process of its own (its own
memory, signals, exit status and run directory; the bed is bit for bit a
plain run's, as the sweep tests check). Workers on other hosts (a
``--scheduler``) start their members as processes (member_child.py).

Per member, a worker thread sends the command line, environment and working
directory over a socket pair, with the member's stdout, stderr, status pipe
and run-directory lock as file descriptors. The child writes ``pid N`` on
its status pipe at once and ``exit N`` when it ends; a pipe that closes
without ``exit`` is a member killed outright. The server ignores SIGINT (the
sweep process stops the members itself) and dies with the sweep process; a
member dies with the server (SIGTERM, on which the runner checkpoints).
Where the server cannot fork a member, the worker starts it as a process.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import select
import selectors
import signal
import socket
import subprocess
import sys
import threading

from packbed.sweep import interpreter
from packbed.sweep.check import CheckFailed, check_failure
from packbed.sweep.member import with_numba_threads

READY = "ready"
#: The member's file descriptors, in the order they travel with its request.
STREAMS = ("stdout", "stderr", "status", "lock")


def _exit_code(exc: SystemExit) -> int:
    return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)


# ---- the server (its own process) ----------------------------------------------------------------------------


def serve(parent_pid: int, control_fd: int, sweep_file: str) -> None:
    from packbed.sweep.member_child import bind_to_parent

    bind_to_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    control = socket.socket(fileno=control_fd)
    from packbed.cli import main

    try:
        with contextlib.redirect_stdout(io.StringIO()):  # the check's listing of the groups: its verdict is enough
            main(["sweep", "--check", sweep_file], prog_name="packbed")
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc)
    if code != 0:
        sys.exit(code)  # its one-line error is on stderr already
    print(READY, flush=True)
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):  # the sweep reads the verdict to the end of both pipes
        os.dup2(null, fd)
    os.close(null)
    signal.signal(signal.SIGCHLD, signal.SIG_IGN)  # the kernel reaps members; their status has its own pipe
    import gc

    gc.freeze()  # what the check built stays out of the members' collections, and so out of their copied pages
    server_pid = os.getpid()
    while True:
        try:
            message, fds, _, _ = socket.recv_fds(control, 1 << 20, len(STREAMS))
        except OSError:
            break
        if not message:  # the sweep closed its end, or died: nothing here to flush or finalise
            os._exit(0)
        if len(fds) != len(STREAMS):
            for fd in fds:
                os.close(fd)
            continue
        try:
            pid = os.fork()
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.write(fds[2], f"error cannot fork ({exc.strerror})\n".encode())
            pid = None
        if pid == 0:
            control.close()
            _member(json.loads(message), fds, server_pid)  # never returns
        for fd in fds:
            os.close(fd)


def _member(request: dict, fds: list[int], server_pid: int) -> None:
    """The forked child: the ``packbed run`` command line of one member, then ``os._exit`` with its status."""
    code = 1
    out, err, status, _lock = fds  # the lock stays open for the child's life, as a process's inherited one does
    try:
        from packbed.sweep.member_child import bind_to_parent

        for signum, handler in ((signal.SIGCHLD, signal.SIG_DFL), (signal.SIGINT, signal.default_int_handler),
                                (signal.SIGTERM, signal.SIG_DFL)):
            signal.signal(signum, handler)  # a fresh interpreter's, as a member started as a process has
        bind_to_parent(server_pid)
        os.dup2(out, 1)
        os.dup2(err, 2)
        os.close(out)
        os.close(err)
        os.write(status, f"pid {os.getpid()}\n".encode())
        os.environ.clear()
        os.environ.update(request["env"])
        if request.get("cwd"):
            os.chdir(request["cwd"])
        from packbed.cli import main

        main(request["args"], prog_name="packbed")
        code = 0
    except SystemExit as exc:
        code = _exit_code(exc)
    except BaseException:  # noqa: BLE001  (whatever it was, the member fails with its traceback, never the server)
        import traceback

        traceback.print_exc()
        code = 1
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        with contextlib.suppress(OSError):
            os.write(status, f"exit {code}\n".encode())
        os._exit(code)


# ---- the sweep's side ----------------------------------------------------------------------------------------


def _read_to_end(streams: dict[str, int]) -> dict[str, bytes]:
    """Everything written to each pipe until its writers have all closed it."""
    data = {name: bytearray() for name in streams}
    with selectors.DefaultSelector() as selector:
        for name, fd in streams.items():
            selector.register(fd, selectors.EVENT_READ, name)
        while selector.get_map():
            for key, _ in selector.select():
                chunk = os.read(key.fd, 65536)
                if chunk:
                    data[key.data] += chunk
                else:
                    selector.unregister(key.fd)
    return {name: bytes(value) for name, value in data.items()}


class ForkServer:
    """``python -P -m packbed.sweep.forkserver`` of one sweep file, started at once: the check, then the members.

    :meth:`wait` gives the check's verdict as :class:`packbed.sweep.check.PipelineCheck` does. ``numba_threads``
    is what each member's compiled kernels may use (numba reads it once, at its import in the server).
    """

    def __init__(self, sweep_file, numba_threads: int | None):
        self.control, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        env = with_numba_threads(dict(os.environ), numba_threads)  # the rule each member's environment follows
        self.numba_threads = env.get("NUMBA_NUM_THREADS")
        self.ready = False
        self._sending = threading.Lock()
        try:
            self.process = subprocess.Popen(
                interpreter.command("packbed.sweep.forkserver", str(os.getpid()), str(theirs.fileno()),
                                    str(sweep_file)),
                stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, pass_fds=(theirs.fileno(),),
                env=interpreter.environment(env))
        finally:
            theirs.close()

    def wait(self) -> str:
        """What the check printed to stderr (warnings, if any) once it has passed; raises :class:`CheckFailed`."""
        if self.ready:
            return ""
        said = _read_to_end({"stdout": self.process.stdout.fileno(), "stderr": self.process.stderr.fileno()})
        self.process.stdout.close()
        self.process.stderr.close()
        stderr = said["stderr"].decode(errors="replace")
        if said["stdout"].decode(errors="replace").strip() == READY:
            self.ready = True
            return stderr
        code, text = check_failure(self.process.wait(), stderr)
        raise CheckFailed(code, text)

    def start(self, args: list[str], env: dict[str, str], cwd: str | None, lock_fd: int) -> "ForkedMember | None":
        """One member forked with this command line; None where the server cannot fork it (start it as a process)."""
        if not self.ready or self.process.poll() is not None or env.get("NUMBA_NUM_THREADS") != self.numba_threads:
            return None
        pipes = {name: os.pipe() for name in STREAMS[:3]}
        theirs = [pipes[name][1] for name in STREAMS[:3]] + [lock_fd]
        request = json.dumps({"args": args, "env": env, "cwd": cwd}).encode()
        try:
            with self._sending:
                socket.send_fds(self.control, [request], theirs)
            sent = True
        except OSError:  # the server is gone
            sent = False
        finally:
            for name in STREAMS[:3]:
                os.close(pipes[name][1])
        ours = {name: pipes[name][0] for name in STREAMS[:3]}
        pid = _read_pid(ours["status"]) if sent else None
        if pid is None:
            for fd in ours.values():
                os.close(fd)
            return None
        return ForkedMember(pid, ours, _open_pidfd(pid, ours["status"]))

    def stop(self) -> None:
        """End the server (its members are stopped by their workers first); closes its pipes too."""
        with contextlib.suppress(OSError):
            self.control.close()
        if self.process.poll() is None:
            try:
                # after the verdict it leaves when its end of the socket pair closes; before it (the sweep is
                # ending without one, as on Ctrl-C), its check has nothing left to tell anyone
                self.process.wait(timeout=5 if self.ready else 0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        for pipe in (self.process.stdout, self.process.stderr):
            with contextlib.suppress(OSError):
                pipe.close()


def _read_pid(fd: int) -> int | None:
    """The ``pid N`` line a forked member writes first; None if the pipe closed without one."""
    line = b""
    while not line.endswith(b"\n"):
        chunk = os.read(fd, 1)
        if not chunk:
            return None
        line += chunk
    words = line.decode(errors="replace").split()
    return int(words[1]) if len(words) == 2 and words[0] == "pid" and words[1].isdigit() else None


def _open_pidfd(pid: int, status_fd: int) -> int | None:
    """A pidfd of the forked member ``pid``, or None where the kernel has none or the member is already ending.

    The member is the only writer of its status pipe: while the pipe holds nothing past ``pid N`` and is still
    open, the member is alive, so it was alive when the pidfd was opened, and the pidfd is the member's.
    """
    try:
        pidfd = os.pidfd_open(pid)
    except (AttributeError, OSError):  # no pidfd_open (Linux < 5.3), or the member is gone already
        return None
    if select.select([status_fd], [], [], 0)[0]:
        os.close(pidfd)
        return None
    return pidfd


class ForkedMember:
    """A forked member, seen the way :mod:`packbed.sweep.member` sees a ``subprocess.Popen`` one.

    Its exit status comes from its status pipe: ``exit N``, or ``-SIGKILL`` for a child that ended without a
    word (killed outright: which signal, its parent alone could tell). Only :meth:`communicate` reads it.
    Signals go through ``pidfd`` where there is one: the server ignores SIGCHLD, so the kernel reaps the member
    the moment it exits, and its pid number may then be handed to another process; a pidfd never is.
    """

    def __init__(self, pid: int, pipes: dict[str, int], pidfd: int | None = None):
        self.pid = pid
        self.returncode: int | None = None
        self._pipes = pipes
        self._pidfd = pidfd
        self._ended = threading.Event()
        self._signalling = threading.Lock()  # a worker's terminate() must not use the pidfd while it is closed
        self._reaped = False  # its pipes have all closed: the member has exited, its pid is no longer its own

    def communicate(self) -> tuple[str, str]:
        try:
            said = _read_to_end(self._pipes)
        finally:
            for fd in self._pipes.values():
                os.close(fd)
            with self._signalling:
                self._reaped = True
                if self._pidfd is not None:
                    os.close(self._pidfd)
                    self._pidfd = None
        words = said["status"].decode(errors="replace").split()
        self.returncode = int(words[-1]) if len(words) >= 2 and words[-2] == "exit" else -signal.SIGKILL
        self._ended.set()
        return said["stdout"].decode(errors="replace"), said["stderr"].decode(errors="replace")

    def poll(self) -> int | None:
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        if not self._ended.wait(timeout):
            raise subprocess.TimeoutExpired(f"forked member {self.pid}", timeout)
        return self.returncode

    def _signal(self, signum: int) -> None:
        with self._signalling:
            if self._reaped:
                return
            with contextlib.suppress(ProcessLookupError):
                if self._pidfd is not None:
                    signal.pidfd_send_signal(self._pidfd, signum)
                else:
                    # Without a pidfd the pid is this member's while it holds its status pipe; between its exit
                    # and communicate() seeing the pipe close, the kernel could in principle hand the pid on.
                    os.kill(self.pid, signum)

    def terminate(self) -> None:
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        self._signal(signal.SIGKILL)


if __name__ == "__main__":
    serve(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3])
