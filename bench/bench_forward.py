"""Benchmark: posed body and Jacobians from the C++ core, against plain numpy in the same run.

    python bench/bench_forward.py [--repeats 200]

Builds (or reuses) the models, then times, single-threaded unless stated:
  - posed body, all 13380 vertices (C++), and the same forward in numpy (ratio reported);
  - Jacobian d v / d params for 500 chosen body vertices (C++);
  - posed body with 2 threads.
Reports medians; results go to BENCHMARKS.md by hand with the machine noted.
"""
from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np


def median_time(fn, repeats: int) -> float:
    fn()  # warm up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args()
    from totalcapture import PartModel
    from totalcapture.model.builder.build import build_models
    body = PartModel.load(build_models(progress=False)["body"])
    rng = np.random.default_rng(0)
    pose = rng.normal(scale=0.3, size=(body.num_joints, 3))
    ident = rng.normal(size=body.num_identity)
    trans = np.array([0.1, -0.2, 0.05])
    ids = np.sort(rng.choice(body.num_vertices, 500, replace=False))
    core = body.core()
    zeros_e = np.zeros(body.num_expressions)
    r = args.repeats
    t_cpp = median_time(lambda: core.forward(pose, ident, zeros_e, trans), r)
    t_cpp2 = median_time(lambda: core.forward(pose, ident, zeros_e, trans, threads=2), r)
    t_np = median_time(lambda: body.forward_numpy(pose, ident, None, trans), max(20, r // 10))
    t_jac = median_time(lambda: core.forward_with_jacobian(pose, ident, zeros_e, trans, vertex_ids=ids), r)
    t_api = median_time(lambda: body.forward(pose, ident, None, trans), r)
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "python": platform.python_version(), "numpy": np.__version__,
        "body_vertices": body.num_vertices, "joints": body.num_joints, "identity": body.num_identity,
        "posed_body_cpp_ms": t_cpp * 1e3, "posed_body_cpp_2threads_ms": t_cpp2 * 1e3,
        "posed_body_python_api_ms": t_api * 1e3,
        "posed_body_numpy_ms": t_np * 1e3, "numpy_over_cpp": t_np / t_cpp,
        "jacobian_500_vertices_ms": t_jac * 1e3, "jacobian_params": body.num_params,
    }
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
