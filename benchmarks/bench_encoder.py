"""Forward time and peak memory of the three encoders of ppo_hetgraph.py against graph size N (CPU).

    python benchmarks/bench_encoder.py                      # N = 100 ... 100,000, all encoders, plus a training run
    python benchmarks/bench_encoder.py --sizes 1000 10000 --no-train

One graph (batch 1): N random points in a square joined by Delaunay edges (about 3N, the env's max_edges), random
node types, every node real. The timed call is the whole policy forward (input features, encoder, decoder, policy
and value heads: Agent.policy) under torch.no_grad, median over repeats after a warm-up. Peak memory is the rise of
the process's resident set (VmHWM after resetting it through /proc/self/clear_refs) during one forward. The growth
exponent is the slope of log(time) against log(N) fitted over N >= --fit-from (below that fixed overheads rule).
mha needs N x N attention weights and masks, so sizes above --mha-max-n are skipped for it.

The training throughput is charts/SPS (env decisions per second, both envs together) at the end of a short real
run of ppo_hetgraph.py with --num-envs 2 and its default world. Writes a table to stdout and JSON to --out.
"""

import argparse
import ctypes
import gc
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

import numpy as np
import torch

import ppo_hetgraph as ph
from explore_env.spaces import stack_observations, synthetic_observation

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def graph_obs(n: int, seed: int = 0) -> dict:
    """A batch-1 observation dict of tensors in the env's format, N real nodes, about one per 4 m^2 as in the
    env's graphs."""
    rng = np.random.default_rng(seed)
    return ph.obs_to_tensors(stack_observations([synthetic_observation(rng, n, n, side_m=2.0 * np.sqrt(n))]))


def encoder_args(name: str):
    """ppo_hetgraph Args of an encoder name: hybrid, gcn or mha."""
    return ph.Args(encoder=name)


def rss_kib(field: str) -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def keep_freed_memory() -> bool:
    """Ask glibc to keep freed large blocks for reuse instead of unmapping them. A forward over a large graph
    allocates many (N, 64) float tensors (25 MB each at N = 100,000); by default glibc maps every block over
    128 KiB fresh and unmaps it on free, so each forward page-faults all of them again. Raising the mmap threshold
    to 32 MiB and the trim threshold to 1 GiB lets freed blocks be reused (262 -> 188 ms for the hybrid encoder at
    100,000 nodes when it was measured), at the cost of a resident set that does not shrink. No-op off glibc."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return False
    m_trim_threshold, m_top_pad, m_mmap_threshold = -1, -2, -3
    ok = libc.mallopt(m_mmap_threshold, 32 * 1024 * 1024) == 1
    ok = (libc.mallopt(m_trim_threshold, 1 << 30) == 1) and ok
    return bool((libc.mallopt(m_top_pad, 64 << 20) == 1) and ok)


def mmap_every_large_allocation() -> bool:
    """glibc keeps freed heap pages, so a warm process's resident set would not rise during a forward. With the
    mmap threshold at 64 KiB every larger tensor is mapped on allocation and unmapped on free, so the resident
    set follows the live tensors and its high-water mark is the forward's peak. It only holds while the heap has
    no large free chunks, so it is called first thing in a separate process (--memory-worker)."""
    try:
        return ctypes.CDLL("libc.so.6").mallopt(-3, 64 * 1024) == 1  # M_MMAP_THRESHOLD
    except OSError:
        return False


def peak_forward_mib(agent, obs) -> float:
    """Resident-set rise during one forward, MiB (in a process that called mmap_every_large_allocation first)."""
    gc.collect()
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")  # reset VmHWM (peak RSS) to the current RSS
        base = rss_kib("VmRSS")
        with torch.no_grad():
            agent.policy(obs)
        return (rss_kib("VmHWM") - base) / 1024.0
    except OSError:  # no /proc: ru_maxrss is a high-water mark since start, an upper bound
        base = rss_kib("VmRSS")
        with torch.no_grad():
            agent.policy(obs)
        return (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024.0


def time_forward_ms(agent, obs, min_repeats: int, budget_s: float) -> float:
    with torch.no_grad():
        agent.policy(obs)  # warm-up
        times, start = [], time.perf_counter()
        while len(times) < min_repeats or (time.perf_counter() - start < budget_s and len(times) < 50):
            t0 = time.perf_counter()
            agent.policy(obs)
            times.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(times)


def fit_exponent(ns, ts, fit_from):
    pts = [(n, t) for n, t in zip(ns, ts) if n >= fit_from and t is not None]
    if len(pts) < 2:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    return float(np.polyfit(x, y, 1)[0])


def training_throughput(timesteps: int) -> dict:
    """charts/SPS at the end of a real run of ppo_hetgraph.py with --num-envs 2 (in a temp dir)."""
    from bench_train import training_run

    return training_run(["--num-envs", "2", "--total-timesteps", str(timesteps), "--no-progress-bar"])


def memory_worker(todo):
    """--memory-worker: peak forward memory of each (encoder, N), in this fresh process."""
    mapped = mmap_every_large_allocation()
    out = []
    for enc, n in todo:
        obs = graph_obs(n)
        torch.manual_seed(0)
        agent = ph.Agent(encoder_args(enc)).eval()
        with torch.no_grad():
            agent.policy(obs)  # warm-up: one-time allocations are not the forward's
        out.append((enc, n, peak_forward_mib(agent, obs) if mapped else None))
        del agent, obs
        gc.collect()
    print(json.dumps(out))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[100, 300, 1000, 3000, 10000, 30000, 100000])
    p.add_argument("--encoders", nargs="+", default=["hybrid", "gcn", "mha"], choices=["hybrid", "gcn", "mha"])
    p.add_argument("--threads", type=int, nargs="+", default=[1],
                   help="torch thread counts to time (1 is the training learner's default; more threads are only "
                        "meaningful on an otherwise idle machine: a busy core stalls every parallel region)")
    p.add_argument("--mha-max-n", type=int, default=10000, help="largest N run for mha (N x N memory)")
    p.add_argument("--fit-from", type=int, default=1000, help="smallest N in the growth-exponent fit")
    p.add_argument("--min-repeats", type=int, default=5)
    p.add_argument("--budget-s", type=float, default=2.0, help="time spent repeating one measurement")
    p.add_argument("--train", action=argparse.BooleanOptionalAction, default=True,
                   help="also measure training throughput from a real ppo_hetgraph.py run")
    p.add_argument("--train-timesteps", type=int, default=1024)
    p.add_argument("--out", default=os.path.join(ROOT, "results", "bench_encoder.json"))
    p.add_argument("--memory-worker", metavar="JSON", help=argparse.SUPPRESS)
    a = p.parse_args()
    if a.memory_worker:
        torch.set_num_threads(1)
        return memory_worker(json.loads(a.memory_worker))
    keep_freed_memory()
    machine = dict(platform=platform.platform(), cpus=os.cpu_count(), torch=torch.__version__)
    try:
        machine["cpu_model"] = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo")
                                    if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    machine["loadavg_at_start"] = os.getloadavg()[0]  # other work on the machine slows every number here
    print(f"# {machine}")
    rows = []
    for n in a.sizes:  # timings first, with the allocator as it normally runs
        obs = graph_obs(n)
        for enc in a.encoders:
            for threads in a.threads:
                row = dict(encoder=enc, n=n, edges=int(obs["edge_mask"].sum()), threads=threads, forward_ms=None,
                           peak_mib=None)
                if enc == "mha" and n > a.mha_max_n:
                    row["skipped"] = f"N > --mha-max-n {a.mha_max_n} (N x N attention)"
                else:
                    torch.set_num_threads(threads)
                    torch.manual_seed(0)
                    row["forward_ms"] = time_forward_ms(ph.Agent(encoder_args(enc)).eval(), obs,
                                                        a.min_repeats, a.budget_s)
                rows.append(row)
                print(f"  timed {enc} N={n} threads={threads}: {row['forward_ms'] or 'skipped'}", file=sys.stderr,
                      flush=True)
        del obs
        gc.collect()
    # peak memory (one thread) in a fresh process whose allocator maps every large tensor from the start
    todo = sorted({(r["encoder"], r["n"]) for r in rows if r["forward_ms"] is not None})
    worker = subprocess.run([sys.executable, os.path.abspath(__file__), "--memory-worker", json.dumps(todo)],
                            capture_output=True, text=True)
    if worker.returncode != 0:
        sys.exit(f"memory worker failed: {worker.stderr[-2000:]}")
    peaks = {(enc, n): mib for enc, n, mib in json.loads(worker.stdout.strip().splitlines()[-1])}
    for r in rows:
        r["peak_mib"] = peaks.get((r["encoder"], r["n"]))

    th = a.threads
    print(f"{'encoder':<8} {'N':>8} {'edges':>8} " + " ".join(f"{f'ms@{t}thr':>10}" for t in th) + f" {'peak_MiB':>9}")
    at = {(r["encoder"], r["n"], r["threads"]): r for r in rows}
    for enc in a.encoders:
        for n in a.sizes:
            cells = [at[(enc, n, t)]["forward_ms"] for t in th]
            r0 = at[(enc, n, th[0])]
            times = " ".join(f"{'skipped':>10}" if c is None else f"{c:10.2f}" for c in cells)
            mem = "" if r0["peak_mib"] is None else f"{r0['peak_mib']:9.1f}"
            print(f"{enc:<13} {n:>8} {r0['edges']:>8} {times} {mem:>9}")

    summary = {}
    for enc in a.encoders:
        for t in th:
            r = [x for x in rows if x["encoder"] == enc and x["threads"] == t]
            ns = [x["n"] for x in r]
            mem = [max(x["peak_mib"], 1e-3) if x["peak_mib"] is not None else None for x in r]
            summary[f"{enc}@{t}thr"] = dict(time_exponent=fit_exponent(ns, [x["forward_ms"] for x in r], a.fit_from),
                                            memory_exponent=fit_exponent(ns, mem, a.fit_from))
        for t in th:
            h, m = at.get(("hybrid", 10000, t)), at.get(("mha", 10000, t))
            if enc == "mha" and h and m and h["forward_ms"] and m["forward_ms"]:
                summary[f"mha_over_hybrid_at_10000@{t}thr"] = m["forward_ms"] / h["forward_ms"]
    print()
    for key, s in summary.items():
        if isinstance(s, dict):
            te = "n/a" if s["time_exponent"] is None else f"{s['time_exponent']:.2f}"
            me = "n/a" if s["memory_exponent"] is None else f"{s['memory_exponent']:.2f}"
            print(f"{key:<12} growth exponent (N >= {a.fit_from}): time {te}, peak memory {me}")
        else:
            print(f"{key}: {s:.1f}x")
    machine["loadavg_at_end"] = os.getloadavg()[0]
    train = None
    if a.train:
        train = training_throughput(a.train_timesteps)
        if "error" in train:
            print(f"training run failed: {train['error']}")
        else:
            print(f"training throughput: {train['sps']:.0f} env decisions/s ({train['steps']} steps, "
                  f"{train['episodes']} episodes, {train['wall_s']:.0f} s wall) from `{train['command']}`")
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out, "w") as f:
        json.dump(dict(machine=machine, settings=vars(a), rows=rows, summary=summary, training=train), f, indent=2)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
