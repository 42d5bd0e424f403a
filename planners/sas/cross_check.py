"""Off-loop cross-check of the EBE LP with OSQP (``cross_check: {solver: osqp, every: N}``).

Every N-th LP is copied into a preallocated slot (only if the worker is idle, so the loop never
waits) and re-solved on a worker thread with OSQP as a QP with P = 0 and the settings an LP needs
(adaptive rho off, polishing on, eps 1e-6). The disagreement is |λ_osqp − λ| / max(1, |λ|); the
largest is reported in the block's status and every one past ``tolerance`` becomes an event.
"""
from __future__ import annotations

import threading

import numpy as np


class OSQPCrossCheck:
    def __init__(self, n_vars: int, n_rows: int, every: int, tolerance: float = 1e-3):
        if every < 1:
            raise ValueError(f"cross_check.every = {every}: expected >= 1")
        import osqp  # noqa: F401  (fail at configuration time, not on the worker)

        self.every = int(every)
        self.tolerance = float(tolerance)
        self._c = np.zeros(n_vars)
        self._A = np.zeros((n_rows, n_vars))
        self._b = np.zeros(n_rows)
        self._lam = 0.0
        self._sample = 0
        self._count = 0
        self._busy = threading.Event()
        self._go = threading.Event()
        self._stop = False
        self._lock = threading.Lock()
        self.max_disagreement = 0.0
        self.checked = 0
        self.failed = 0
        self._events: list[dict] = []
        self._thread = threading.Thread(target=self._run, name="sas-osqp-check", daemon=True)
        self._thread.start()

    def offer(self, sample: int, c, A, b, lam: float) -> None:
        """Called on the loop after each optimal LP: copies every N-th one if the worker is idle."""
        self._count += 1
        if self._count % self.every or self._busy.is_set():
            return
        np.copyto(self._c, c)
        np.copyto(self._A, A)
        np.copyto(self._b, b)
        self._lam = float(lam)
        self._sample = int(sample)
        self._busy.set()
        self._go.set()

    def _run(self) -> None:
        import osqp
        from scipy import sparse

        while True:
            self._go.wait()
            self._go.clear()
            if self._stop:
                return
            try:
                n = self._c.shape[0]
                prob = osqp.OSQP()
                prob.setup(sparse.csc_matrix((n, n)), -self._c, sparse.csc_matrix(self._A),
                           np.full(self._b.shape, -np.inf), self._b, verbose=False, adaptive_rho=False,
                           polishing=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=200000)
                res = prob.solve(raise_error=False)
                lam = float(-res.info.obj_val)
                ok = res.info.status_val in (1, 2)   # solved / solved inaccurate
                dis = abs(lam - self._lam) / max(1.0, abs(self._lam)) if ok else float("inf")
                with self._lock:
                    self.checked += 1
                    if not ok:
                        self.failed += 1
                    elif dis > self.max_disagreement:
                        self.max_disagreement = dis
                    if dis > self.tolerance:
                        self._events.append({"type": "sas_cross_check", "sample": self._sample,
                                             "lambda": self._lam, "lambda_osqp": lam if ok else None,
                                             "disagreement": dis, "osqp_status": res.info.status})
            finally:
                self._busy.clear()

    def drain(self) -> list[dict]:
        with self._lock:
            ev, self._events = self._events, []
        return ev

    def status(self) -> dict:
        with self._lock:
            return {"checked": self.checked, "failed": self.failed, "max_disagreement": self.max_disagreement}

    def close(self) -> None:
        self._stop = True
        self._go.set()
