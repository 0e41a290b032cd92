"""The runner's claims: which process makes a run, so that runners side by side on one results folder share the plan.

A run in progress holds ``<csv>.claim``, one line: ``<host> <pid> <step> <steps> <process space> <process start>``.
It is created atomically (:func:`claim`) and rewritten every :data:`HEARTBEAT_S` with the step the run has reached
(:func:`write_claim`), which ``--list`` shows (:func:`status`). A claim is taken over when its process is known to be
dead: when it names this machine's boot and process namespace and a process that no longer runs (by its pid and its
start time, so a pid given since to another program does not keep the claim alive); or, from any machine, when it
has been left unrefreshed for :data:`CLAIM_TIMEOUT_S`. The claim is judged again after it is moved aside
(:func:`_take_over`), so a runner that takes it over never removes the claim another runner has made meanwhile. A
file :data:`STOP_FILE` in the results folder makes every runner on it finish its current runs and start no other.

Every function takes the run's CSV path (:meth:`benchmarks.run.Job.path`); the claim lies beside it.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

from benchmarks import checkpoint

#: A run in progress rewrites its claim this often (seconds), with the step it has reached.
HEARTBEAT_S = 60
#: A claim not rewritten for this long (seconds) is taken to be left by a process that died, and is taken over.
CLAIM_TIMEOUT_S = 30 * 60
#: A file of this name in the results folder makes every runner on it finish its current runs and start no other.
STOP_FILE = "STOP"


def claim_file(csv_path: Path) -> Path:
    """The claim of the run whose CSV is ``csv_path``: ``<csv>.claim``."""
    return csv_path.with_suffix(".claim")


def stop_requested(out: Path) -> bool:
    """Whether ``out`` holds :data:`STOP_FILE`: no runner on it starts a run."""
    return (out / STOP_FILE).exists()


def process_space() -> str:
    """Where a pid means one process: this boot of this kernel and this pid namespace (Linux), as
    ``<boot id>/<namespace inode>``; ``-`` where either is unknown. Host names are no such mark, since machines that
    share a results folder may have one name."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
        namespace = os.readlink("/proc/self/ns/pid")
    except OSError:
        return "-"
    inode = namespace.partition("[")[2].rstrip("]")
    return f"{boot}/{inode}" if boot and inode.isdigit() and " " not in boot else "-"


def process_start(pid: int) -> str:
    """When a process started, in clock ticks after boot (field 22 of Linux's ``/proc/<pid>/stat``), as text; ``-``
    where unknown. With its pid and :func:`process_space` it names one process: a pid that the kernel has given to
    another process since has another start."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return "-"
    after_name = stat.rpartition(")")[2].split()  # field 2, the name in parentheses, may hold spaces
    return after_name[19] if len(after_name) > 19 and after_name[19].isdigit() else "-"


def write_claim(marker: Path, step: int = 0, steps: int = 0) -> None:
    """Write a claim's line, ``<host> <pid> <step> <steps> <process space> <process start>``, atomically: the file
    exists all along, so no other process can create it meanwhile, and its modification time says the run is
    alive."""
    tmp = marker.parent / f"{marker.name}.{os.getpid()}.tmp"
    pid = os.getpid()
    tmp.write_text(f"{socket.gethostname()} {pid} {step} {steps} {process_space()} {process_start(pid)}\n")
    os.replace(tmp, marker)


def _pid_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)  # signal 0 sends nothing: it only asks whether the pid exists
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, run by another user
        return True
    return True


def left_by_dead_process(fields: list[str]) -> bool:
    """Whether a claim's line names a process that is known to have died: one in this process space whose pid no
    longer runs, or whose pid now runs a process of another start (the kernel has given the pid to another program).
    A claim from elsewhere, from an older runner (four fields), or whose pid runs with no start to compare (five
    fields, or a start unknown) is not known dead, and waits for ``CLAIM_TIMEOUT_S``."""
    if len(fields) not in (5, 6) or not fields[1].isdigit() or fields[4] == "-" or fields[4] != process_space():
        return False
    pid = int(fields[1])
    if not _pid_runs(pid):
        return True
    return len(fields) == 6 and fields[5] != "-" and process_start(pid) not in ("-", fields[5])


def _claim_fields(marker: Path) -> list[str]:
    try:
        return marker.read_text().split()
    except OSError:  # gone meanwhile, or unreadable: no process is named
        return []


def _is_stale(marker: Path) -> bool:
    """Whether a claim is to be taken over: not rewritten for ``CLAIM_TIMEOUT_S``, or left by a process known to be
    dead (:func:`left_by_dead_process`)."""
    try:
        age = time.time() - marker.stat().st_mtime
    except OSError:  # gone meanwhile: nothing to take over
        return False
    return age > CLAIM_TIMEOUT_S or left_by_dead_process(_claim_fields(marker))


def _take_over(marker: Path) -> None:
    """Remove a stale claim, but never one that another process has written since it was judged stale.

    Two runners may judge one stale claim at once. Unlinking it by name would let the slower one remove the claim
    the faster one has just made, and both would run the run. So the claim is first renamed to a name of this
    process's own (one process wins the rename of any one file), and judged again there: a fresh claim found so is
    put back where no claim is (``os.link`` fails on an existing name; without hard links, ``os.replace``)."""
    held = marker.parent / f"{marker.name}.{os.getpid()}.taken.tmp"
    try:
        os.rename(marker, held)
    except FileNotFoundError:  # gone meanwhile: the exclusive create in :func:`claim` decides
        return
    if not _is_stale(held):
        try:
            os.link(held, marker)
        except FileExistsError:  # its process's heartbeat, or a third runner, has written the name again
            pass
        except OSError:  # a filesystem without hard links
            os.replace(held, marker)
    held.unlink(missing_ok=True)


def claim(csv_path: Path, steps: int) -> bool:
    """Claim the run whose CSV is ``csv_path`` (of ``steps`` env steps) for this process: create ``<csv>.claim``
    atomically. False when the run is done, or claimed by another live process (here or on another machine sharing
    the folder); a stale claim (:func:`_is_stale`) is taken over (:func:`_take_over`)."""
    if csv_path.exists():
        return False
    marker = claim_file(csv_path)
    marker.parent.mkdir(parents=True, exist_ok=True)
    if _is_stale(marker):
        _take_over(marker)
    try:
        os.close(os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    write_claim(marker, 0, steps)
    return True


def release(csv_path: Path) -> None:
    """Remove this process's claim of the run whose CSV is ``csv_path`` (done, failed or not started)."""
    claim_file(csv_path).unlink(missing_ok=True)


def status(path: Path, saved: Path) -> str:
    """What ``--list`` says of the run whose CSV is ``path``: ``done``, ``todo``, or ``running`` with who runs it and
    how far it has come, and the step of its checkpoint ``saved`` where there is one."""
    if path.exists():
        return f"done     {path}"
    marker = claim_file(path)
    resumes = ""
    if saved.exists():
        try:
            resumes = f"; its checkpoint is at step {checkpoint.read_meta(saved)['step']}"
        except (checkpoint.CheckpointError, KeyError):
            resumes = f"; its checkpoint {saved.name} cannot be read"
    try:
        age = time.time() - marker.stat().st_mtime
        fields = marker.read_text().split()
    except OSError:
        return f"todo     {path}" + (f"  ({resumes[2:]})" if resumes else "")
    if age > CLAIM_TIMEOUT_S:
        return f"todo     {path}  (its claim was last refreshed {age / 60:.0f} min ago: to be taken over{resumes})"
    if left_by_dead_process(fields):
        return f"todo     {path}  (its claim's process, pid {fields[1]} here, has died: to be taken over{resumes})"
    if len(fields) in (4, 5, 6) and fields[2].isdigit() and fields[3].isdigit():
        host, pid, step, steps = fields[:4]
        return f"running  {path}  (step {step} of {steps}, on {host} pid {pid}, refreshed {age:.0f} s ago{resumes})"
    return f"running  {path}" + (f"  ({resumes[2:]})" if resumes else "")
