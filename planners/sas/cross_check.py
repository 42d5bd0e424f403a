"""Off-loop cross-check of the EBE LP with OSQP (``cross_check: {solver: osqp, every: N}``).

Every N-th LP is copied into a preallocated buffer (only if the checker is idle, so the loop never
waits) and re-solved in a separate process with OSQP as a QP with P = 0 and the settings an LP
needs (adaptive rho off, polishing on, eps 1e-7). A process, not a thread: OSQP's Python set-up
holds the GIL for milliseconds at a time, which made the 2 ms loop overrun. The disagreement is
|obj_osqp − obj| / max(1, |obj|) on the LP objective cᵀx; the largest is reported in the block's
status and every one past ``tolerance`` becomes an event; an LP OSQP fails to solve is an event
with ``failed: true`` (and ``last_failure`` in the status).

When it lands: in a paced run a result is taken whenever it is there (the loop never waits). In a
lockstep run (``rtcore.contracts.offloop.lockstep()`` at construction) the result of the job sent
at the i-th offered LP is taken at the (i + ``every // 2``)-th, waiting for the checker if need
be, so its event has the same sample index in every run and a lockstep record is reproducible.
"""
from __future__ import annotations

import multiprocessing

import numpy as np

from rtcore.contracts import offloop
from rtcore.contracts.events import EventType

#: how long a lockstep run waits for one result before it counts the check as failed
LOCKSTEP_WAIT_S = 120.0

SAS_CROSS_CHECK = EventType("sas_cross_check", "OSQP disagreed with the custom LP beyond tolerance, or failed "
                            "to solve it (failed: true, disagreement and objective_osqp null)",
                            "sample, objective, objective_osqp, disagreement, osqp_status, failed", quiet=True)


def _worker(conn, n_vars: int, n_rows: int) -> None:
    """Checker process: receives [sample, objective, c, A, b] buffers, answers with OSQP's result."""
    import osqp
    from scipy import sparse

    buf = np.empty(2 + n_vars + n_rows * n_vars + n_rows)
    while True:
        try:
            nbytes = conn.recv_bytes_into(buf)
        except (EOFError, OSError):
            return
        if nbytes == 0:
            return
        sample, obj = int(buf[0]), float(buf[1])
        c = buf[2:2 + n_vars]
        A = buf[2 + n_vars:2 + n_vars + n_rows * n_vars].reshape(n_rows, n_vars)
        b = buf[2 + n_vars + n_rows * n_vars:]
        prob = osqp.OSQP()
        prob.setup(sparse.csc_matrix((n_vars, n_vars)), -c, sparse.csc_matrix(A), np.full(n_rows, -np.inf), b,
                   verbose=False, adaptive_rho=False, polishing=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=200000)
        res = prob.solve(raise_error=False)
        ok = res.info.status_val in (1, 2)   # solved / solved inaccurate
        try:
            conn.send((sample, obj, float(-res.info.obj_val) if ok else None, str(res.info.status)))
        except (BrokenPipeError, EOFError, OSError):
            return  # the daemon closed its end (end of run): nothing to report to


class OSQPCrossCheck:
    def __init__(self, n_vars: int, n_rows: int, every: int, tolerance: float = 1e-3):
        if every < 1:
            raise ValueError(f"cross_check.every = {every}: expected >= 1")
        import osqp  # noqa: F401  (fail at configuration time, not in the checker)

        self.every = int(every)
        self.tolerance = float(tolerance)
        self.n_vars = n_vars
        self.n_rows = n_rows
        self._buf = np.zeros(2 + n_vars + n_rows * n_vars + n_rows)
        self._count = 0
        self._busy = False
        # lockstep: the job's result is taken at offer number ``_due`` (deterministic), else polled
        self.lockstep = offloop.lockstep()
        self.lag = max(1, self.every // 2)
        self._due = 0
        self.max_disagreement = 0.0
        self.checked = 0
        self.failed = 0
        self.last_failure: str | None = None  # OSQP's status of the last LP it failed to solve
        self._events: list[dict] = []
        ctx = multiprocessing.get_context("spawn")   # no fork of a process with threads (Zenoh)
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_worker, args=(child, n_vars, n_rows), name="sas-osqp-check", daemon=True)
        self._proc.start()
        child.close()

    def offer(self, sample: int, c, A, b, objective: float) -> None:
        """Called on the loop after an optimal LP: sends every N-th one if the checker is idle."""
        self._count += 1
        if self.lockstep and self._busy and self._count >= self._due:
            self._wait()
        if self._count % self.every:
            return
        if self._busy:
            if self.lockstep:
                return
            self._poll()
            if self._busy:
                return
        n, m = self.n_vars, self.n_rows
        buf = self._buf
        buf[0] = sample
        buf[1] = objective
        buf[2:2 + n] = c
        buf[2 + n:2 + n + m * n].reshape(m, n)[:] = A
        buf[2 + n + m * n:] = b
        try:
            self._conn.send_bytes(buf)
        except (BrokenPipeError, OSError):
            self.failed += 1
            return
        self._busy = True
        self._due = self._count + self.lag

    def _wait(self) -> None:
        """Lockstep: block until the pending result is in (or the checker is gone), take it."""
        try:
            ready = self._conn.poll(LOCKSTEP_WAIT_S)
        except (EOFError, OSError):
            ready = False
        if ready:
            self._poll()
        if self._busy:  # no answer: the check failed, the run goes on
            self._busy = False
            self.checked += 1
            self._result(-1, 0.0, None, f"no answer within {LOCKSTEP_WAIT_S:g} s")

    def _poll(self) -> None:
        try:
            while self._conn.poll():
                sample, obj, obj_osqp, status = self._conn.recv()
                self._busy = False
                self.checked += 1
                self._result(sample, obj, obj_osqp, status)
        except (EOFError, OSError):
            self._busy = False

    def _result(self, sample: int, obj: float, obj_osqp: float | None, status: str) -> None:
        if obj_osqp is None:  # OSQP did not solve it: no disagreement to speak of
            self.failed += 1
            self.last_failure = status
            self._events.append(SAS_CROSS_CHECK(sample=sample, objective=obj, objective_osqp=None,
                                                 disagreement=None, osqp_status=status, failed=True))
            return
        dis = abs(obj_osqp - obj) / max(1.0, abs(obj))
        self.max_disagreement = max(self.max_disagreement, dis)
        if dis > self.tolerance:
            self._events.append(SAS_CROSS_CHECK(sample=sample, objective=obj, objective_osqp=obj_osqp,
                                                 disagreement=dis, osqp_status=status, failed=False))

    def drain(self) -> list[dict]:
        if self._busy and not self.lockstep:
            self._poll()
        ev, self._events = self._events, []
        return ev

    def status(self) -> dict:
        if not self.lockstep:
            self._poll()
        return {"checked": self.checked, "failed": self.failed, "last_failure": self.last_failure,
                "max_disagreement": self.max_disagreement}

    def close(self) -> None:
        try:
            self._conn.send_bytes(b"")
        except (BrokenPipeError, OSError):
            pass
        self._proc.join(timeout=2.0)
        if self._proc.is_alive():
            self._proc.terminate()
