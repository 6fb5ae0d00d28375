"""Setting up the thread that keeps the bus cycle, as ros2_control's realtime tools do.

Four steps, each allowed to fail with a printed note instead of an error (a laptop without
the privilege still runs, only with worse timing):

* :func:`configure_sched_fifo` - the calling thread (and the threads it starts afterwards: they
  inherit the policy) under ``SCHED_FIFO`` at ``priority``;
* :func:`lock_memory` - ``mlockall(MCL_CURRENT | MCL_FUTURE)`` through libc, so no page of the
  process is paged out under the loop;
* :func:`collector_out_of_the_loop` - everything allocated so far frozen (``gc.freeze``: never
  scanned again) and the cyclic collector disabled for the run;
* :func:`hold_cpu_latency` - a PM QoS request through ``/dev/cpu_dma_latency`` (as ``cyclictest``
  makes by default): no CPU enters an idle state whose exit takes longer than the bound (0 us: an
  idle CPU polls instead of halting), for as long as the request's file stays open. On a virtual
  machine a halted virtual CPU is woken through the host, which is where the HIL's wake-up tail came
  from (docs/hil.md).

:class:`RealtimeSetup` does the four and undoes what can be undone (policy, collector, the latency
request) at the end.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import sys
from dataclasses import dataclass, field

from kejia_arm.errors import InputError

#: SCHED_FIFO priority of the loop threads (ros2_control's default for its control thread is 50).
LOOP_PRIORITY = 50
MCL_CURRENT, MCL_FUTURE = 1, 2


def configure_sched_fifo(priority: int = LOOP_PRIORITY) -> str | None:
    """The calling thread under SCHED_FIFO at ``priority``; returns None, or why it could not be done."""
    if not hasattr(os, "sched_setscheduler"):
        return "SCHED_FIFO is not available on this OS"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as e:
        return f"SCHED_FIFO refused ({e.strerror or e}); the loop runs under the normal scheduler"
    return None


def lock_memory() -> str | None:
    """``mlockall(MCL_CURRENT | MCL_FUTURE)``; returns None, or why it could not be done."""
    name = ctypes.util.find_library("c")
    if name is None:
        return "libc not found: memory not locked"
    libc = ctypes.CDLL(name, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        err = ctypes.get_errno()
        return f"mlockall refused ({os.strerror(err)}); memory not locked"
    return None


def unlock_memory() -> None:
    name = ctypes.util.find_library("c")
    if name is not None:
        ctypes.CDLL(name).munlockall()


#: where Linux takes PM QoS CPU latency requests (a 32-bit bound in us, held while the file is open)
CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
#: the environment variable that sets the bound of every process's request (inherited by the drives and the
#: probe's children): an integer in us, or ``off`` for no request; unset: 0
CPU_LATENCY_ENV = "KEJIA_CPU_LATENCY_US"


def cpu_latency_from_env(environ: dict[str, str] | None = None) -> int | None:
    """The bound ``KEJIA_CPU_LATENCY_US`` asks for (None: ``off``); a value that is neither is an error."""
    text = (os.environ if environ is None else environ).get(CPU_LATENCY_ENV, "0").strip().lower()
    if text in ("off", "none", "no"):
        return None
    try:
        value = int(text)
    except ValueError:
        raise InputError(f"{CPU_LATENCY_ENV}={text!r}: give a bound in us (0 .. 2^31 - 1) or 'off'") from None
    if not 0 <= value < 2**31:
        raise InputError(f"{CPU_LATENCY_ENV}={value}: outside 0 .. 2^31 - 1 us")
    return value


def hold_cpu_latency(bound_us: int = 0, device: str = CPU_LATENCY_DEVICE) -> tuple[int | None, str | None]:
    """Ask that no CPU take longer than ``bound_us`` to leave an idle state; returns (the open file
    descriptor that holds the request - close it to drop the request, or None; why not, or None)."""
    if not 0 <= int(bound_us) < 2**31:
        raise ValueError(f"cpu latency bound {bound_us} us is outside 0 .. 2^31 - 1")
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as e:
        return None, f"{device} not writable ({e.strerror or e}); CPUs may halt between cycles"
    try:
        os.write(fd, int(bound_us).to_bytes(4, sys.byteorder, signed=True))
    except OSError as e:
        os.close(fd)
        return None, f"{device} refused the request ({e.strerror or e}); CPUs may halt between cycles"
    return fd, None


def collector_out_of_the_loop() -> bool:
    """Collect once, freeze what exists, disable the collector; returns whether it was enabled."""
    was = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    return was


@dataclass
class RealtimeSetup:
    """The four steps for this thread; ``notes`` holds what the OS refused (printed once, to stderr).
    ``cpu_latency_us``: the PM QoS bound held while set up (None: no request; default from ``KEJIA_CPU_LATENCY_US``)."""

    priority: int = LOOP_PRIORITY
    fifo: bool = True
    lock: bool = True
    cpu_latency_us: int | None = field(default_factory=lambda: cpu_latency_from_env())
    latency_device: str = CPU_LATENCY_DEVICE
    notes: list[str] = field(default_factory=list)
    _policy: tuple[int, int] | None = None
    _gc_was: bool = True
    _locked: bool = False
    _latency_fd: int | None = None

    def enter(self) -> RealtimeSetup:
        self._gc_was = collector_out_of_the_loop()
        if self.lock:
            note = lock_memory()
            self._locked = note is None
            if note:
                self.notes.append(note)
        if self.fifo:
            try:
                self._policy = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            except (AttributeError, OSError):
                self._policy = None
            note = configure_sched_fifo(self.priority)
            if note:
                self._policy = None
                self.notes.append(note)
        if self.cpu_latency_us is not None and self._latency_fd is None:
            self._latency_fd, note = hold_cpu_latency(self.cpu_latency_us, self.latency_device)
            if note:
                self.notes.append(note)
        for note in self.notes:
            print(f"note: {note}", file=sys.stderr, flush=True)
        return self

    def enter_collector(self) -> None:
        """Freeze again what was allocated since :meth:`enter` (e.g. a long set-up), collector still off."""
        gc.collect()
        gc.freeze()
        gc.disable()

    def exit(self) -> None:
        if self._policy is not None:
            try:
                os.sched_setscheduler(0, self._policy[0], os.sched_param(self._policy[1]))
            except OSError:
                pass
            self._policy = None
        if self._locked:
            unlock_memory()
            self._locked = False
        if self._latency_fd is not None:
            os.close(self._latency_fd)  # the request ends with its file
            self._latency_fd = None
        gc.unfreeze()
        if self._gc_was:
            gc.enable()

    @property
    def fifo_active(self) -> bool:
        return self._policy is not None

    @property
    def cpu_latency_held(self) -> bool:
        return self._latency_fd is not None

    def __enter__(self) -> RealtimeSetup:
        return self.enter()

    def __exit__(self, *exc: object) -> None:
        self.exit()
