"""The batched exact CLF-box solver against the scalar one and qpsolvers + OSQP, in one run.

    python benchmarks/qp_batch.py [--rounds 7] [--osqp-problems 300]

Problems: m = 4 inputs (the biped's), w = 1000 (Table III), u_max = 5, u_ref ~ N(0, 4²), ψ1 ~ N(0, 2²),
ψ0 ~ N(0, 5²), seeded. About half of the rows have an active CLF row, and a third of those also
have an input at its limit: both of the solver's branches are exercised.

Per batch size N, interleaved round by round, medians over ``--rounds`` rounds:

- ``solve_clf_box_batch`` on the whole batch, in one call [µs per problem]: compiled
  (``pdqp_gym.qp.clf_box_jit``) when Numba is installed, else numpy;
- its numpy solver (``solve_checked``) on the same batch, when Numba is installed;
- the same batch split in two halves solved on 2 threads (numpy releases the GIL in its loops);
- the scalar exact solver ``solve_clf_box`` in a Python loop over the rows [µs per problem];
- the torch version (``pdqp_gym.qp.clf_box_torch``, float64 on the CPU, torch's own threads) when
  torch is installed;
- ``qpsolvers.solve_qp(..., solver="osqp")`` with default settings, as a user would call it, on the
  first ``--osqp-problems`` rows [µs per problem] (N-independent; measured once per round).

The table gives µs per problem and QPs/s. The last line is the ratio against qpsolvers + OSQP per
problem at N = 1,024 (goal ≥ 300×), and the QPs/s there (goal ≥ 1,000,000 on 2 cores).
"""

from __future__ import annotations

import argparse
import statistics
import time
import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import qpsolvers

from pdqp_gym.qp import ClfBoxQP, clf_box_jit, solve_clf_box
from pdqp_gym.qp.clf_box_batch import ACTIVE, solve_checked, solve_clf_box_batch

M, W, U_MAX = 4, 1000.0, 5.0
SIZES = (1, 64, 1024, 16384)
clock = time.perf_counter


def problems(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return rng.normal(0, 4, (n, M)), rng.normal(0, 2, (n, M)), rng.normal(0, 5, n)


def time_batch(u_ref, a, b) -> float:
    start = clock()
    solve_clf_box_batch(u_ref, a, b, W, np.full(M, U_MAX))
    return clock() - start


def time_numpy(u_ref, a, b) -> float:
    lim = np.full(M, U_MAX)
    start = clock()
    solve_checked(u_ref, a, b, W, lim)
    return clock() - start


def time_threads(pool, u_ref, a, b) -> float:
    half = len(b) // 2
    lim = np.full(M, U_MAX)
    start = clock()
    futures = [pool.submit(solve_clf_box_batch, u_ref[s], a[s], b[s], W, lim)
               for s in (slice(0, half), slice(half, None))]  # fmt: skip
    for f in futures:
        f.result()
    return clock() - start


def time_torch(solver, tensors) -> float:
    start = clock()
    solver(*tensors)
    return clock() - start


def time_scalar(u_ref, a, b) -> float:
    rows = [(r.tolist(), s.tolist(), float(c)) for r, s, c in zip(u_ref, a, b)]
    lim = [U_MAX] * M
    start = clock()
    for r, s, c in rows:
        solve_clf_box(r, s, c, W, lim)
    return clock() - start


def time_osqp(u_ref, a, b) -> float:
    dense = [ClfBoxQP(r, s, c, W, np.full(M, U_MAX)).to_dense() for r, s, c in zip(u_ref, a, b)]
    args = []
    for d in dense:
        up, lo = np.isfinite(d.upper), np.isfinite(d.lower)
        args.append((d.H, d.f, np.vstack([d.A[up], -d.A[lo]]), np.concatenate([d.upper[up], -d.lower[lo]])))
    start = clock()
    for P, q, G, h in args:
        qpsolvers.solve_qp(P, q, G, h, solver="osqp")
    return clock() - start


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--osqp-problems", type=int, default=300)
    args = parser.parse_args(argv)
    warnings.filterwarnings("ignore")

    batches = {n: problems(n) for n in SIZES}
    big = batches[SIZES[-1]]
    share = np.mean(solve_clf_box_batch(*big, W, np.full(M, U_MAX))[2] == ACTIVE)
    osqp_set = tuple(x[: args.osqp_problems] for x in big)
    try:
        import torch

        from pdqp_gym.qp.clf_box_torch import solve_clf_box_batch_torch

        tensors = {n: (*(torch.tensor(x) for x in batch), W, torch.full((M,), U_MAX, dtype=torch.float64))
                   for n, batch in batches.items()}  # fmt: skip
    except ImportError:
        tensors = {}
    samples: dict[tuple[str, int], list[float]] = {}
    with ThreadPoolExecutor(max_workers=2) as pool:
        for _ in range(args.rounds):
            for n, (u_ref, a, b) in batches.items():
                samples.setdefault(("batch", n), []).append(time_batch(u_ref, a, b) / n)
                if clf_box_jit.AVAILABLE:
                    samples.setdefault(("batch, numpy", n), []).append(time_numpy(u_ref, a, b) / n)
                if n >= 2:
                    samples.setdefault(("batch, 2 threads", n), []).append(
                        time_threads(pool, u_ref, a, b) / n
                    )
                if tensors:
                    elapsed = time_torch(solve_clf_box_batch_torch, tensors[n])
                    samples.setdefault(("torch (CPU)", n), []).append(elapsed / n)
                k = min(n, 2048)
                samples.setdefault(("scalar loop", n), []).append(time_scalar(u_ref[:k], a[:k], b[:k]) / k)
            samples.setdefault(("qpsolvers + OSQP", 0), []).append(time_osqp(*osqp_set) / args.osqp_problems)

    med = {key: statistics.median(v) * 1e6 for key, v in samples.items()}
    osqp = med[("qpsolvers + OSQP", 0)]
    print(f"CLF-box QPs, m = {M}, w = {W:g}: {share:.0%} of rows with an active CLF row; "
          f"median µs per problem over {args.rounds} rounds\n")  # fmt: skip
    header = "| method | " + " | ".join(f"N = {n:,}" for n in SIZES) + " |"
    print(header)
    print("|---" * (len(SIZES) + 1) + "|")
    for method in ("batch", "batch, numpy", "batch, 2 threads", "torch (CPU)", "scalar loop"):
        if ("batch", SIZES[0]) in med and (method, SIZES[-1]) not in med:
            continue
        cells = [f"{med[(method, n)]:.3g} µs ({1e6 / med[(method, n)]:,.0f}/s)" if (method, n) in med else "–"
                 for n in SIZES]  # fmt: skip
        print(f"| {method} | " + " | ".join(cells) + " |")
    print(f"| qpsolvers + OSQP (default settings) | {osqp:.3g} µs per problem, any N | | | |")
    best = min(med[("batch", 1024)], med[("batch, 2 threads", 1024)])
    print(f"\nN = 1,024: batched exact solver {osqp / best:,.0f}x faster than qpsolvers + OSQP per problem "
          f"(goal >= 300x), {1e6 / best:,.0f} QPs/s (goal >= 1,000,000)")  # fmt: skip


if __name__ == "__main__":
    main()
