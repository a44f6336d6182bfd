"""One process of a multi-process driver run (started by tests/test_distributed.py).

``python _multiprocess_driver.py N_PROCESSES PROCESS_ID PORT OUT GENERATIONS SLEEP_S``: joins
the cluster on 127.0.0.1:PORT (N_PROCESSES 1: none), runs a small DE with a checkpoint in
OUT (resuming it if there), process 0 sleeping SLEEP_S in its callback after every chunk (so
a test can kill it mid-run), and process 0 writes OUT/result.npz.
"""

import os
import sys
import time

from bipedjax.runner import distributed as dist


def main() -> None:
    n, pid, port, out, generations, sleep_s = sys.argv[1:7]
    n, pid = int(n), int(pid)
    dist.initialize(dist.resolve(f"127.0.0.1:{port}", n, pid) if n > 1 else None, timeout_s=60)
    import numpy as np

    from tests_objective import SETTINGS, objective  # noqa: E402 - after initialize
    from bipedjax import runner

    def callback(p):
        time.sleep(float(sleep_s))

    res = runner.run(
        "de",
        objective,
        **SETTINGS,
        generations=int(generations),
        checkpoint=os.path.join(out, "checkpoint.npz"),
        resume=True,
        callback=callback if pid == 0 else None,
    )
    if pid == 0:
        np.savez(
            os.path.join(out, "result.npz"),
            x=res.x,
            fun=res.fun,
            history=res.history,
            nfev=res.nfev,
        )


if __name__ == "__main__":
    main()
