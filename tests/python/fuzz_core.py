"""A fuzzer of totalcapture._core: every public function, method, constructor and property of the
extension, found by introspection, called with random arguments.

    python tests/python/fuzz_core.py --calls 20000 [--seed 0]      # the driver: workers, crashes
    python tests/python/fuzz_core.py --worker --seed S --first I --calls N --log FILE

Arguments come from GENERATORS, an explicit allow-list keyed by parameter name (read from
pybind11's signature of each entry): valid values of the small models the worker builds (a
random LbsModel made through the _core API; the real Frank model for FrankModel entries),
mutated ones (wrong shapes and dtypes, NaN, inf, huge and negative numbers, out-of-range indices,
missing and unknown keys, corrupted model files) and plain garbage (None, strings, bytes, dicts,
objects). An entry with a parameter no generator knows is reported (`unknown_parameters`), so a new
binding is fuzzed as soon as its arguments are named like existing ones and named otherwise.

A worker runs calls one after another, writing each call to its log before making it; a worker
that dies of a signal is a crash (the driver restarts the next one after the call that killed it),
one that stops answering for HANG_SECONDS a hang. Python exceptions are the expected outcome of
bad arguments; only SystemError (a C-API misuse) counts against the extension.
"""
from __future__ import annotations

import argparse
import json
import re
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

HANG_SECONDS = 60.0
# Relative weights of expensive entries (calls per entry scale with them; the rest weigh 1).
WEIGHTS = {"FrankModel.load": 0.3, "FrankModel.fit": 0.6, "FrankModel.forward_with_jacobian": 0.5,
           "load_model": 0.5, "load_model_file": 0.5, "track_frame": 0.6, "refine_window": 0.3}


# ---- entries ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Entry:
    name: str            # "LbsModel.forward", "load_model", "FitOptions.body_sigma_m.set"
    kind: str            # function, constructor, method, static, getter, setter
    owner: Optional[str]
    attr: str
    params: tuple        # parameter names, self excluded; "**kwargs" for keyword constructors


def _signature_params(obj) -> tuple:
    """Parameter names from pybind11's docstring signature ('f(self: X, a: int, b: object = None)')."""
    doc = (getattr(obj, "__doc__", None) or "").strip()
    line = doc.splitlines()[0] if doc else ""
    if "Overloaded function" in doc:
        line = next((ln for ln in doc.splitlines() if re.match(r"\s*1\.", ln)), line)
    m = re.search(r"\((.*)\)\s*(->|$)", line)
    if not m:
        return ()
    out, depth, cur = [], 0, ""
    for ch in m.group(1):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            out.append(cur)
            cur = ""
        else:
            cur += ch
    if cur.strip():
        out.append(cur)
    names = []
    for p in out:
        name = p.strip().split(":")[0].split("=")[0].strip()
        if name and name not in ("self", "/", "*"):
            names.append(name)
    return tuple(names)


SKIPPED_DUNDERS = {"__init__", "__new__", "__doc__", "__module__", "__dict__", "__weakref__", "__hash__",
                   "__reduce__", "__reduce_ex__", "__init_subclass__", "__subclasshook__", "__class__"}


def public_entries(core) -> list[Entry]:
    """Every public entry of the module: functions, classes' constructors, methods (their own
    dunders too: repr, eq, copy, pickle), static methods and properties (get and set)."""
    out = []
    for name, obj in sorted(vars(core).items()):
        if name.startswith("_"):
            continue
        if isinstance(obj, type):
            if issubclass(obj, BaseException):
                continue
            out.append(Entry(f"{name}()", "constructor", name, "__init__", _signature_params(obj.__init__)))
            for attr, member in sorted(vars(obj).items()):
                if attr in SKIPPED_DUNDERS or (attr.startswith("_") and not attr.startswith("__")):
                    continue
                if isinstance(member, property):
                    out.append(Entry(f"{name}.{attr}", "getter", name, attr, ()))
                    if member.fset is not None:
                        out.append(Entry(f"{name}.{attr}.set", "setter", name, attr, ("value",)))
                elif isinstance(member, staticmethod):
                    out.append(Entry(f"{name}.{attr}", "static", name, attr, _signature_params(member.__func__)))
                elif callable(member):
                    out.append(Entry(f"{name}.{attr}", "method", name, attr, _signature_params(member)))
        elif callable(obj):
            out.append(Entry(name, "function", None, name, _signature_params(obj)))
    return out


# ---- the worker's models and files ---------------------------------------------------------------
class Context:
    """What generators draw valid values from: a small LbsModel (built through _core), the real
    Frank model and its keypoint tables, options, and model files (valid and corrupted)."""

    def __init__(self, core, frank_path: Optional[str], tmp: Path, rng: np.random.Generator) -> None:
        self.core, self.tmp, self.rng = core, tmp, rng
        self.lbs_arrays = small_lbs_arrays(np.random.default_rng(7))
        self.lbs = core.LbsModel(**self.lbs_arrays)
        self.part_file = tmp / "small.tcm"
        write_small_model_file(self.part_file, self.lbs_arrays)
        self.part_bytes = self.part_file.read_bytes()
        self.frank_path = frank_path
        self.frank = core.FrankModel.load(frank_path) if frank_path else None
        self.frank_sets = frank_sets(frank_path) if frank_path else {}
        self.frank_variants = frank_variants(frank_path, tmp) if frank_path else []
        self.counter = 0
        self.clean = False                       # generating a valid value: no garbage, no mutation

    def dirty(self, p: float) -> bool:
        """Whether to make this value wrong (with probability p, never while generating a clean one)."""
        return not self.clean and self.rng.random() < p

    def new_path(self, suffix: str = ".tcm") -> Path:
        self.counter += 1
        return self.tmp / f"f{self.counter % 50}{suffix}"


def small_lbs_arrays(rng: np.random.Generator, n: int = 40, j: int = 5, k: int = 3, e: int = 2) -> dict:
    parents = np.array([-1] + [int(rng.integers(0, i)) for i in range(1, j)], dtype=np.int32)
    indptr, sj, sw = [0], [], []
    for _ in range(n):
        m = int(rng.integers(1, 4))
        ids = rng.choice(j, size=m, replace=False)
        w = rng.random(m) + 0.1
        sj += list(ids)
        sw += list(w / w.sum())
        indptr.append(len(sj))
    return dict(vertices=rng.normal(scale=0.3, size=(n, 3)), faces=rng.integers(0, n, size=(2 * n, 3)).astype(np.int32),
                parents=parents, joints=rng.normal(scale=0.3, size=(j, 3)),
                skin_indptr=np.array(indptr, np.int32), skin_joints=np.array(sj, np.int32), skin_weights=np.array(sw),
                identity_basis=rng.normal(scale=0.01, size=(n, 3, k)),
                identity_joint_basis=rng.normal(scale=0.01, size=(j, 3, k)),
                expression_basis=rng.normal(scale=0.01, size=(n, 3, e)))


def write_small_model_file(path: Path, arrays: dict) -> None:
    from totalcapture.model.part_model import PartModel
    n, j = len(arrays["vertices"]), len(arrays["parents"])
    PartModel(name="fuzz", joint_names=[f"j{i}" for i in range(j)],
              expression_names=[f"e{i}" for i in range(arrays["expression_basis"].shape[2])],
              metadata={"kind": "part", "source": {"assets": "fuzz", "licence": "CC0-1.0"}, "generator": "fuzz"},
              **arrays).save(path)
    assert n > 0


def frank_sets(frank_path: str) -> dict:
    from totalcapture.model.frank_model import FrankModel
    m = FrankModel.load(frank_path)
    return {name: {"name": name, "group": m.keypoint_info[name]["group"], "indptr": reg[0], "ids": reg[1],
                   "weights": reg[2], "torso": m.keypoint_info[name]["torso"]}
            for name, reg in m.keypoint_regressors.items()} | {"__rest__": m.forward(m.zero_params()),
                                                                "__regs__": m.keypoint_regressors}


def _split_container(data: bytes) -> tuple[dict, bytes]:
    mlen, blen = struct.unpack_from("<QQ", data, 8)
    return json.loads(data[24:24 + mlen].decode("utf-8")), data[24 + mlen:]


def _join_container(manifest: dict, blob: bytes) -> bytes:
    text = json.dumps(manifest, default=str).encode("utf-8", "surrogatepass")
    text += b" " * (-len(text) % 8)
    return b"TCMODEL\0" + struct.pack("<QQ", len(text), len(blob)) + text + blob


def frank_variants(frank_path: str, tmp: Path) -> list[Path]:
    """Copies of frank.tcm each with one manifest field made wrong (their blobs intact)."""
    manifest, blob = _split_container(Path(frank_path).read_bytes())
    edits = []

    def torso(m):
        next(iter(m["keypoints"].values()))["torso"] = [0, 99999]

    def joints(m):
        next(iter(m["keypoints"].values()))["joints"] = ["hand_l"] * 3

    def group(m):
        next(iter(m["keypoints"].values()))["group"] = "feet"

    def block(m):
        m["parameter_blocks"][1]["size"] = -5

    def kind(m):
        m["parameter_blocks"][0]["maps"][0]["count"] = "three"

    for edit in (torso, joints, group, block, kind):
        m = json.loads(json.dumps(manifest))
        try:
            edit(m)
        except (KeyError, IndexError, StopIteration, TypeError):
            continue
        p = tmp / f"frank_{edit.__name__}.tcm"
        p.write_bytes(_join_container(m, blob))
        edits.append(p)
    return edits


# ---- value generators ---------------------------------------------------------------------------
class Junk:
    """An object numpy and pybind11 know nothing about."""

    def __repr__(self) -> str:
        return "<Junk>"


def chaos(rng: np.random.Generator) -> Any:
    """Garbage of any kind."""
    pick = int(rng.integers(0, 24))
    return [None, 0, -1, 2 ** 31 - 1, 2 ** 63, -2 ** 64, 1e308, float("nan"), float("inf"), True, "", "x" * 100,
            "\udcff", b"\xff\x00", [], [[]], {}, {"a": 1}, (1, 2), Junk(), np.zeros(0), np.zeros((0, 3)),
            np.array([1 + 2j]), np.array(["a", "b"])][pick]


def mutate_array(a: np.ndarray, rng: np.random.Generator) -> Any:
    """A valid array made wrong in one way (or kept)."""
    a = np.asarray(a)
    how = int(rng.integers(0, 16))
    if how == 0:
        return a
    if how == 1 and a.size:
        b = a.astype(np.float64).copy()
        b.flat[int(rng.integers(0, b.size))] = rng.choice([np.nan, np.inf, -np.inf, 1e308, -1e308])
        return b
    if how == 2:
        return a.reshape(-1)
    if how == 3 and a.ndim >= 1:
        return np.concatenate([a, a[:1]]) if len(a) else a[None]
    if how == 4:
        return a[:max(len(a) - 1, 0)] if a.ndim else a
    if how == 5:
        return a.astype(bool)
    if how == 6:
        return a.astype(np.complex128)
    if how == 7:
        return a.astype(str)
    if how == 8:
        return a.astype(object)
    if how == 9 and a.size:
        b = a.copy()
        b.flat[int(rng.integers(0, b.size))] = rng.choice([-1, 2 ** 31 - 1, -2 ** 31, 10 ** 6]) if a.dtype.kind in "iu" else 1e12
        return b
    if how == 10:
        return a.T if a.ndim > 1 else a[:, None]
    if how == 11:
        return a.tolist()
    if how == 12:
        return np.asfortranarray(a) if a.ndim > 1 else a[::-1]
    if how == 13:
        return np.zeros((0,) + a.shape[1:], dtype=a.dtype)
    if how == 14 and a.dtype.kind in "iu":
        return a.astype(np.int64) + 2 ** 40
    return a.astype(np.float32) if a.dtype.kind == "f" else a.astype(np.uint8)


CLEAN = {"on": False}                            # set by make_call while it generates a clean value


def maybe(valid: Callable[[], Any], rng: np.random.Generator, p_chaos: float = 0.15, p_mutate: float = 0.35) -> Any:
    if CLEAN["on"]:
        return valid()
    u = rng.random()
    if u < p_chaos:
        return chaos(rng)
    v = valid()
    if u < p_chaos + p_mutate and isinstance(v, np.ndarray):
        return mutate_array(v, rng)
    return v


def gen_lbs_array(name: str):
    def gen(ctx: Context, entry: Entry) -> Any:
        return maybe(lambda: ctx.lbs_arrays[name].copy(), ctx.rng)
    return gen


def _lbs_block(ctx: Context, size: int, shape: tuple) -> Any:
    return maybe(lambda: ctx.rng.normal(scale=float(ctx.rng.choice([0.1, 1.0, 100.0])), size=shape), ctx.rng)


def gen_pose(ctx, entry):
    return _lbs_block(ctx, 0, (ctx.lbs.num_joints, 3)) if entry.owner == "LbsModel" else chaos(ctx.rng)


def gen_identity(ctx, entry):
    if entry.attr == "refine_window":
        return gen_previous(ctx, entry)
    return None if ctx.rng.random() < 0.2 else _lbs_block(ctx, 0, (ctx.lbs.num_identity,))


def gen_expression(ctx, entry):
    return None if ctx.rng.random() < 0.2 else _lbs_block(ctx, 0, (ctx.lbs.num_expressions,))


def gen_translation(ctx, entry):
    return None if ctx.rng.random() < 0.2 else _lbs_block(ctx, 0, (3,))


def _n_points(ctx, entry) -> int:
    if entry.owner == "LbsModel":
        return ctx.lbs.num_vertices
    return ctx.frank.num_points if ctx.frank is not None else 10


def gen_ids(ctx, entry):
    n = _n_points(ctx, entry)
    if ctx.rng.random() < (0.02 if entry.attr == "forward" else 0.005):
        return None                                               # every point (large for Frank)
    return maybe(lambda: ctx.rng.integers(0, n, size=int(ctx.rng.integers(0, 60))).astype(np.int32), ctx.rng)


def gen_threads(ctx, entry):
    return int(ctx.rng.choice([1, 2, 0, -1, 256, 257, 2 ** 31 - 1])) if not ctx.dirty(0.1) else chaos(ctx.rng)


def gen_params(ctx, entry):
    n = ctx.frank.num_params if ctx.frank is not None else 10
    scale = float(ctx.rng.choice([0.0, 0.1, 1.0, 1e3, 1e6]))
    return maybe(lambda: ctx.rng.normal(scale=scale, size=n), ctx.rng)


def gen_part(ctx, entry):
    return int(ctx.rng.choice([0, 1, 2, 3, 4, 6, -1, 2 ** 31 - 1, -2 ** 31])) if not ctx.dirty(0.2) else chaos(ctx.rng)


def _one_set(ctx: Context, name: str) -> dict:
    base = ctx.frank_sets[name]
    indptr, ids, w = base["indptr"], base["ids"], base["weights"]
    k = len(indptr) - 1
    rest = ctx.frank_sets["__rest__"]
    rows = np.repeat(np.arange(k), np.diff(indptr))
    targets = np.zeros((k, 3))
    np.add.at(targets, rows, w[:, None] * rest[ids])
    unit = float(ctx.rng.choice([10.0, 0.01, 3.28])) if ctx.dirty(0.5) else 1.0   # a clean set is in metres
    targets = targets * unit + ctx.rng.normal(scale=0.01, size=(k, 3))
    conf = np.where(ctx.rng.random(k) < 0.1, 0.0, 1.0)
    s = {"name": name, "group": base["group"], "indptr": indptr.copy(), "ids": ids.copy(), "weights": w.copy(),
         "targets": targets, "confidences": conf, "torso": list(base["torso"])}
    rng = ctx.rng
    if ctx.dirty(0.5):                                        # one field made wrong
        key = str(rng.choice(list(s) + ["extra"]))
        if key == "extra":
            s["confidence"] = 1.0
        elif rng.random() < 0.3:
            del s[key]
        elif isinstance(s[key], np.ndarray):
            s[key] = mutate_array(s[key], rng)
        elif key == "torso":
            s[key] = [int(v) for v in rng.integers(-5, 200, size=int(rng.integers(0, 6)))]
        elif key == "name":
            s[key] = str(rng.choice(["body25", "hand21_left", "face70", "nope", ""])) if rng.random() < 0.8 else chaos(rng)
        else:
            s[key] = str(rng.choice(["body", "hands", "face", "feet"])) if rng.random() < 0.8 else chaos(rng)
    if ctx.dirty(0.1):                                        # more rows than the convention has
        extra = int(rng.integers(1, 200))
        s["indptr"] = np.concatenate([indptr, indptr[-1] + np.arange(1, extra + 1)]).astype(np.int32)
        s["ids"] = np.concatenate([ids, np.zeros(extra, np.int32)])
        s["weights"] = np.concatenate([w, np.ones(extra)])
        s["targets"] = np.zeros((k + extra, 3))
        s["confidences"] = np.ones(k + extra)
    return s


def gen_sets(ctx, entry):
    if ctx.frank is None or ctx.dirty(0.08):
        return chaos(ctx.rng)
    names = [n for n in ctx.frank_sets if not n.startswith("__")]
    picked = list(ctx.rng.choice(names, size=int(ctx.rng.integers(0, 4)), replace=ctx.rng.random() < 0.1))
    if ctx.rng.random() < 0.6 and "body25" in names:
        picked.insert(0, "body25")
    if ctx.clean:
        picked = list(dict.fromkeys(picked)) or ["body25"]
    sets = [_one_set(ctx, str(n)) for n in picked]
    if ctx.dirty(0.1) and sets:
        sets[int(ctx.rng.integers(0, len(sets)))] = chaos(ctx.rng)
    return tuple(sets) if ctx.dirty(0.1) else sets


def cheap_options(ctx: Context) -> Any:
    core, rng = ctx.core, ctx.rng
    kw = dict(rigid_iterations=int(rng.integers(0, 4)), body_iterations=int(rng.integers(0, 4)),
              pose_iterations=int(rng.integers(0, 2)), all_iterations=int(rng.integers(0, 4)),
              warm_start=bool(rng.random() < 0.3), icp=core.IcpOptions(searches=1, lm_iterations=1))
    if ctx.dirty(0.3):                                        # one option at a random value
        name = str(rng.choice([n for n in core.FitOptions().to_dict() if n not in ("icp", "limits")]))
        kw[name] = option_value(ctx, "FitOptions", name)
    try:
        return core.FitOptions(**kw)
    except Exception:                                             # an option the constructor refuses
        return core.FitOptions(all_iterations=1, body_iterations=1, rigid_iterations=1)


def gen_options(ctx, entry):
    if entry.attr == "visible_vertices":
        return gen_visibility(ctx)
    if ctx.clean:
        return cheap_options(ctx)
    u = ctx.rng.random()
    if u < 0.15:
        return chaos(ctx.rng)
    if u < 0.2:
        return ctx.core.IcpOptions()
    if u < 0.25:
        return None
    return cheap_options(ctx)


def gen_visibility(ctx: Context) -> Any:
    """VisibilityOptions for visible_vertices: the defaults, one option at a random value, or another type."""
    if ctx.clean or ctx.rng.random() < 0.3:
        return None if ctx.rng.random() < 0.5 else ctx.core.VisibilityOptions()
    u = ctx.rng.random()
    if u < 0.3:
        return chaos(ctx.rng)
    if u < 0.45:
        return cheap_options(ctx)                                  # an options class of another kind
    name = str(ctx.rng.choice(list(ctx.core.VisibilityOptions().to_dict())))
    try:
        return ctx.core.VisibilityOptions(**{name: option_value(ctx, "VisibilityOptions", name)})
    except Exception:                                             # a value the constructor refuses
        return ctx.core.VisibilityOptions()


def gen_cloud(ctx, entry):
    rng = ctx.rng
    if rng.random() < 0.6:
        return None
    if ctx.dirty(0.15):
        return chaos(rng)
    n = int(rng.integers(0, 400))
    d = {"points": rng.normal(scale=0.5, size=(n, 3)) + [0, 0, 1]}
    if rng.random() < 0.3:
        d["normals"] = rng.normal(size=(n, 3))
    if rng.random() < 0.3:
        d["sensor_centres"] = rng.normal(size=(int(rng.integers(1, 3)), 3))
        d["sensor_index"] = rng.integers(-1, 3, size=n).astype(np.int32)
    if ctx.dirty(0.4):
        key = str(rng.choice(list(d) + ["colours"]))
        d[key] = mutate_array(d[key], rng) if key in d else np.zeros((n, 3))
    return d


def corrupt_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    how = int(rng.integers(0, 8))
    b = bytearray(data)
    if how == 0:
        return bytes(b[:int(rng.integers(0, len(b)))])
    if how == 1:
        return bytes(b) + b"\0" * int(rng.integers(1, 16))
    if how <= 4:
        lo, hi = (0, 24) if how == 2 else (24, 24 + struct.unpack_from("<Q", data, 8)[0]) if how == 3 else (0, len(b))
        for _ in range(int(rng.integers(1, 4))):
            b[int(rng.integers(lo, max(hi, lo + 1)))] = int(rng.integers(0, 256))
        return bytes(b)
    manifest, blob = _split_container(data)
    arrays = manifest.get("arrays", {})
    if how == 5 and arrays:
        spec = arrays[str(rng.choice(list(arrays)))]
        field = str(rng.choice(["shape", "offset", "nbytes", "dtype", "crc32"]))
        spec[field] = [chaos(rng) if rng.random() < 0.5 else -1, 10 ** 12][int(rng.integers(0, 2))] \
            if field != "shape" else [int(v) for v in rng.integers(-2, 10 ** 6, size=int(rng.integers(0, 4)))]
    elif how == 6:
        key = str(rng.choice(list(manifest) or ["format"]))
        manifest[key] = [None, 1, "x", [], {}, {"a": [1]}][int(rng.integers(0, 6))]
    else:
        text = json.dumps(manifest, default=str).encode()
        text = text[:-1] + b', "format": "dup"}' if rng.random() < 0.5 else text.replace(b'"', b'"\xff', 1)
        text += b" " * (-len(text) % 8)
        return b"TCMODEL\0" + struct.pack("<QQ", len(text), len(blob)) + text + blob
    return _join_container(manifest, blob)


def gen_path(ctx, entry):
    rng = ctx.rng
    u = rng.random()
    frank = entry.owner == "FrankModel"
    if ctx.clean:
        return ctx.frank_path if frank else str(ctx.part_file)
    if u < 0.15:
        return chaos(rng)
    if u < 0.25:
        return str(rng.choice([str(ctx.tmp / "missing.tcm"), str(ctx.tmp), "", "/dev/null", "/proc/self/mem", "a\0b"]))
    if frank:
        if u < 0.35 and ctx.frank_path:
            return ctx.frank_path
        if u < 0.7 and ctx.frank_variants:
            return str(ctx.frank_variants[int(rng.integers(0, len(ctx.frank_variants)))])
    if u < 0.4:
        return ctx.part_file if rng.random() < 0.5 else str(ctx.part_file)
    p = ctx.new_path()
    p.write_bytes(corrupt_bytes(ctx.part_bytes, rng))
    return str(p)


def option_value(ctx: Context, cls: str, name: str) -> Any:
    """A value for option `name` of class `cls`: of its type (often out of range) or garbage."""
    rng = ctx.rng
    current = getattr(getattr(ctx.core, cls)(), name)
    if ctx.dirty(0.2):
        return chaos(rng)
    if isinstance(current, bool):
        return bool(rng.random() < 0.5)
    if isinstance(current, int):
        return int(rng.choice([0, 1, -1, 3, 10, 100, 10 ** 7, -2 ** 31, 2 ** 31 - 1]))
    if isinstance(current, float):
        return float(rng.choice([0.0, -1.0, 1e-3, 0.5, 1.0, 2.0, 1e300, np.nan, np.inf, -np.inf]))
    if isinstance(current, str):
        return str(rng.choice(["none", "huber", "cauchy", "dense", "sparse", "dense_schur", "bogus", ""]))
    if name == "icp":
        return ctx.core.IcpOptions() if rng.random() < 0.5 else {"searches": option_value(ctx, "IcpOptions", "searches")}
    if name == "limits":
        n = int(rng.integers(0, 4))
        block = str(rng.choice(["body_pose", "left_hand_pose", "nope", "translation"]))
        return [(block, mutate_array(np.tile(np.eye(3), (n, 1, 1)), rng), -np.ones((n, 3)), np.ones((n, 3)))]
    if isinstance(current, tuple):
        return maybe(lambda: rng.random(len(current)), rng)
    return chaos(rng)


def gen_value(ctx, entry):
    return option_value(ctx, entry.owner, entry.attr)


def gen_kwargs(ctx, entry):
    names = list(getattr(ctx.core, entry.owner)().to_dict())
    kw = {}
    for _ in range(int(ctx.rng.integers(0, 4))):
        name = str(ctx.rng.choice(names + ["not_an_option", "warm_strat"]))
        kw[name] = option_value(ctx, entry.owner, name) if name in names else 1
    return kw


def gen_other(ctx, entry):
    u = ctx.rng.random()
    if u < 0.4:
        return instance(ctx, entry.owner)
    if u < 0.6:
        return instance(ctx, str(ctx.rng.choice(["FitOptions", "IcpOptions", "LbsModel"])))
    return chaos(ctx.rng)


def gen_state(ctx, entry):
    """__setstate__'s state: an options dict, mutated."""
    if not (entry.owner or "").endswith("Options"):
        return chaos(ctx.rng)
    d = getattr(ctx.core, entry.owner)().to_dict()
    if ctx.rng.random() < 0.6 and d:
        name = str(ctx.rng.choice(list(d)))
        d[name] = option_value(ctx, entry.owner, name)
    return d if ctx.rng.random() < 0.8 else chaos(ctx.rng)


def gen_model(ctx, entry):
    return ctx.frank if not ctx.dirty(0.1) else chaos(ctx.rng)


def gen_before_previous(ctx, entry):
    return None if ctx.rng.random() < 0.3 else gen_previous(ctx, entry)


def gen_previous(ctx, entry):
    return maybe(lambda: np.zeros(ctx.frank.num_params) + ctx.rng.normal(scale=float(ctx.rng.choice([0.0, 0.05, 1e3])),
                                                                  size=ctx.frank.num_params), ctx.rng)


def gen_seconds(ctx, entry):
    if ctx.clean:
        return 1 / 30
    return float(ctx.rng.choice([1 / 30, 1 / 60, 0.0, -1.0, 1e-9, 1e9, np.nan, np.inf])) if not ctx.dirty(0.1) \
        else chaos(ctx.rng)


def gen_flag(ctx, entry):
    return bool(ctx.rng.random() < 0.5) if not ctx.dirty(0.1) else chaos(ctx.rng)


def camera_dict(ctx: Context) -> dict:
    rng = ctx.rng
    cam = {"R": np.eye(3), "t": np.array([0.0, 0.0, 2.0]), "fx": 500.0, "fy": 500.0, "cx": 160.0, "cy": 120.0,
           "skew": 0.0, "width": 320, "height": 240}
    if ctx.dirty(0.5):
        key = str(rng.choice(list(cam) + ["focal"]))
        if key == "focal":
            cam[key] = 1.0
        elif rng.random() < 0.2:
            del cam[key]
        elif isinstance(cam[key], np.ndarray):
            cam[key] = mutate_array(cam[key], rng)
        else:
            cam[key] = rng.choice([0, -1, 1e9, np.nan, np.inf, 2 ** 31 - 1, 10 ** 6]) if rng.random() < 0.8 else chaos(rng)
    return cam


def gen_camera(ctx, entry):
    return camera_dict(ctx) if not ctx.dirty(0.1) else chaos(ctx.rng)


def gen_normals(ctx, entry):
    return None if ctx.rng.random() < 0.5 else maybe(lambda: ctx.rng.normal(size=ctx.lbs_arrays["vertices"].shape), ctx.rng)


def gen_downscale(ctx, entry):
    return int(ctx.rng.choice([1, 2, 4, 0, -1, 10 ** 6, 2 ** 31 - 1])) if not ctx.dirty(0.1) else chaos(ctx.rng)


def gen_near(ctx, entry):
    return float(ctx.rng.choice([0.05, 0.0, -1.0, 1e9, np.nan, np.inf, 1e-12])) if not ctx.dirty(0.1) else chaos(ctx.rng)


def gen_flow(ctx, entry):
    rng = ctx.rng
    if rng.random() < 0.4:
        return None
    if ctx.dirty(0.1):
        return chaos(rng)
    n_points = (ctx.frank.num_unified if ctx.clean else ctx.frank.num_points) if ctx.frank is not None else 10
    m = int(rng.integers(0, 50))
    views = int(rng.integers(1 if ctx.clean else 0, 3))
    d = {"cameras": [camera_dict(ctx) for _ in range(views)],
         "vertices": rng.integers(0, n_points, size=m).astype(np.int32),
         "camera": rng.integers(0, max(views, 1) if ctx.clean else 2, size=m).astype(np.int32),
         "targets": rng.normal(scale=100, size=(m, 2)) + 150}
    if ctx.dirty(0.5):
        key = str(rng.choice(list(d)))
        if rng.random() < 0.2:
            del d[key]
        elif key == "cameras":
            d[key] = chaos(rng) if rng.random() < 0.5 else [chaos(rng)]
        else:
            d[key] = mutate_array(d[key], rng)
    return d


def gen_track(ctx, entry):
    if ctx.clean:
        return ctx.core.TrackOptions(refine_iterations=int(ctx.rng.integers(1, 3)))
    u = ctx.rng.random()
    if u < 0.15:
        return chaos(ctx.rng)
    if u < 0.3 and "TrackOptions" in dir(ctx.core):
        name = str(ctx.rng.choice(list(ctx.core.TrackOptions().to_dict())))
        try:
            return ctx.core.TrackOptions(**{name: option_value(ctx, "TrackOptions", name)})
        except Exception:                                         # an option the constructor refuses
            pass
    return ctx.core.TrackOptions(refine_iterations=int(ctx.rng.integers(1, 3)))


def gen_frames(ctx, entry):
    rng = ctx.rng
    if ctx.dirty(0.1):
        return chaos(rng)
    out = []
    for _ in range(int(rng.integers(3, 6) if ctx.clean else rng.integers(0, 5))):
        f = {"keypoint_sets": gen_sets(ctx, entry), "start": gen_previous(ctx, entry)}
        if rng.random() < 0.4:
            f["flow"] = gen_flow(ctx, entry)
        if ctx.dirty(0.15):
            del f[str(rng.choice(list(f)))]
        out.append(f if not ctx.dirty(0.05) else chaos(rng))
    return out


def doc_options(obj) -> list[str]:
    """Keyword options listed in a binding's doc ("Options:" then "    name (type, default ...)")."""
    doc = getattr(obj, "__doc__", "") or ""
    return re.findall(r"^\s{4}(\w+) \(\w+, default", doc[doc.find("Options:"):], flags=re.M) if "Options:" in doc else []


def gen_function_kwargs(ctx, entry) -> dict:
    names = doc_options(getattr(ctx.core, entry.attr))
    kw = {}
    for _ in range(int(ctx.rng.integers(0, 4))):
        name = str(ctx.rng.choice(names + ["not_an_option"]))
        kw[name] = ctx.rng.choice([0, 1, 2, -1, 0.5, 1e9, np.nan, True, "x", None])
        kw[name] = kw[name].item() if hasattr(kw[name], "item") else kw[name]
    return kw


GENERATORS: dict[str, Callable[[Context, Entry], Any]] = {
    **{name: gen_lbs_array(name) for name in ("vertices", "faces", "parents", "joints", "skin_indptr", "skin_joints",
                                              "skin_weights", "identity_basis", "identity_joint_basis",
                                              "expression_basis")},
    "pose": gen_pose, "identity": gen_identity, "expression": gen_expression, "translation": gen_translation,
    "vertex_ids": gen_ids, "point_ids": gen_ids, "threads": gen_threads, "params": gen_params, "initial": gen_params,
    "part": gen_part, "keypoint_sets": gen_sets, "options": gen_options, "cloud": gen_cloud, "path": gen_path,
    "value": gen_value, "**kwargs": gen_kwargs, "kwargs": gen_kwargs, "b": gen_other,
    "arg0": lambda ctx, entry: gen_state(ctx, entry) if entry.attr == "__setstate__" else gen_other(ctx, entry),
    "memo": lambda ctx, entry: {} if ctx.rng.random() < 0.7 else chaos(ctx.rng),
    "model": gen_model, "previous": gen_previous, "before_previous": gen_before_previous, "identity_params": gen_previous,
    "seconds_since_previous": gen_seconds, "seconds_before_previous": gen_seconds, "seconds_per_frame": gen_seconds,
    "hold_identity": gen_flag, "flow": gen_flow, "track": gen_track, "frames": gen_frames, "camera": gen_camera,
    "normals": gen_normals, "downscale": gen_downscale, "near_m": gen_near,
}


def unknown_parameters(entries: list[Entry]) -> dict[str, list[str]]:
    """entry -> its parameters no generator knows (the fuzzer would only pass them garbage)."""
    return {e.name: [p for p in e.params if p not in GENERATORS] for e in entries
            if any(p not in GENERATORS for p in e.params)}


def instance(ctx: Context, owner: Optional[str]) -> Any:
    if owner == "LbsModel":
        return ctx.lbs
    if owner == "FrankModel":
        return ctx.frank
    if owner == "TrackOptions":
        return ctx.core.TrackOptions() if ctx.rng.random() < 0.7 else gen_track(ctx, Entry("", "", None, "", ()))
    if owner in ("FitOptions", "IcpOptions"):
        return getattr(ctx.core, owner)() if ctx.rng.random() < 0.7 else (
            cheap_options(ctx) if owner == "FitOptions" else ctx.core.IcpOptions(searches=2))
    if (owner or "").endswith("Options"):                        # the tracking's nested options classes
        return getattr(ctx.core, owner)()
    return chaos(ctx.rng)


def make_call(ctx: Context, entry: Entry) -> tuple[Callable, list, dict]:
    """The callable and its random arguments: all valid (35 % of calls, so that calls reach past
    the checks), all but one valid (35 %), or anything."""
    u = ctx.rng.random()
    params = [p for p in entry.params if p not in ("**kwargs", "kwargs")] or ["**kwargs"]
    dirty_one = str(ctx.rng.choice(params)) if 0.35 <= u < 0.7 else None
    mode = "clean" if u < 0.35 else "one" if u < 0.7 else "any"
    generators = dict(GENERATORS)
    for name, gen in GENERATORS.items():
        def wrapped(c, e, gen=gen, name=name):
            c.clean = mode == "clean" or (mode == "one" and name != dirty_one)
            CLEAN["on"] = c.clean
            try:
                return gen(c, e)
            finally:
                c.clean = mode == "clean"
                CLEAN["on"] = False
        generators[name] = wrapped
    ctx.clean = mode == "clean"
    try:
        return _make_call(ctx, entry, generators)
    finally:
        ctx.clean = False


def _make_call(ctx: Context, entry: Entry, generators: dict) -> tuple[Callable, list, dict]:
    core = ctx.core
    kwargs_entry = "**kwargs" in entry.params or "kwargs" in entry.params
    named = [p for p in entry.params if p not in ("**kwargs", "kwargs")]
    if entry.kind == "function":
        # Functions take their parameters by keyword (some are keyword-only), options in **kwargs.
        kwargs = {p: generators.get(p, lambda c, e: chaos(c.rng))(ctx, entry) for p in named}
        if kwargs and ctx.dirty(0.15):
            del kwargs[str(ctx.rng.choice(list(kwargs)))]           # a missing argument
        if kwargs_entry:
            kwargs.update(gen_function_kwargs(ctx, entry))
        return getattr(core, entry.attr), [], kwargs
    args = [] if kwargs_entry else [generators.get(p, lambda c, e: chaos(c.rng))(ctx, entry) for p in entry.params]
    kwargs = generators["**kwargs"](ctx, entry) if kwargs_entry else {}
    if not kwargs_entry and args and ctx.dirty(0.15):
        args = args[:int(ctx.rng.integers(0, len(args)))]          # missing arguments
    cls = getattr(core, entry.owner)
    if entry.kind == "constructor":
        return cls, args, kwargs
    if entry.kind == "static":
        return getattr(cls, entry.attr), args, kwargs
    self = instance(ctx, entry.owner) if not ctx.dirty(0.05) else chaos(ctx.rng)
    if entry.kind == "getter":
        return (lambda s=self: getattr(s, entry.attr)), [], {}
    if entry.kind == "setter":
        return (lambda v, s=self: setattr(s, entry.attr, v)), args[:1] or [None], {}
    return getattr(cls, entry.attr), [self] + args, kwargs


def make_call_with_garbage(ctx: Context, entry: Entry) -> tuple[Callable, list, dict]:
    """The entry called with garbage for every parameter."""
    core = ctx.core
    args = [chaos(ctx.rng) for p in entry.params if p not in ("**kwargs", "kwargs")]
    if entry.kind == "function":
        return getattr(core, entry.attr), args, {}
    cls = getattr(core, entry.owner)
    if entry.kind in ("constructor", "static"):
        return (cls if entry.kind == "constructor" else getattr(cls, entry.attr)), args, {}
    if entry.kind in ("getter", "setter"):
        return (lambda: getattr(instance(ctx, entry.owner), entry.attr)), [], {}
    return getattr(cls, entry.attr), [instance(ctx, entry.owner)] + args, {}


def describe(entry: Entry, args: list, kwargs: dict) -> str:
    def short(v):
        if isinstance(v, np.ndarray):
            return f"array{v.shape}{v.dtype}"
        text = repr(v)
        return text if len(text) < 60 else text[:57] + "..."
    return f"{entry.name}({', '.join([short(a) for a in args] + [f'{k}={short(v)}' for k, v in kwargs.items()])})"


def schedule(entries: list[Entry], calls: int, seed: int) -> list[int]:
    """Entry index of each call: every entry its share by weight, at least twice, shuffled."""
    w = np.array([WEIGHTS.get(e.name, 1.0) for e in entries])
    counts = np.maximum(2, np.floor(w / w.sum() * calls)).astype(int)
    order = np.repeat(np.arange(len(entries)), counts)
    rng = np.random.default_rng(seed)
    rng.shuffle(order)
    if len(order) < calls:
        order = np.concatenate([order, rng.choice(len(entries), size=calls - len(order), p=w / w.sum())])
    return [int(i) for i in order[:calls]]


# ---- worker and driver --------------------------------------------------------------------------
def worker(seed: int, first: int, calls: int, log: Path, frank_path: Optional[str]) -> None:
    from totalcapture import _core as core
    import warnings
    warnings.simplefilter("ignore")
    entries = public_entries(core)
    order = schedule(entries, calls, seed)
    with tempfile.TemporaryDirectory() as tmp, open(log, "a", buffering=1) as out:
        ctx = Context(core, frank_path, Path(tmp), np.random.default_rng([seed, first]))
        out.write(json.dumps({"ready": True}) + "\n")
        for i in range(first, calls):
            entry = entries[order[i]]
            ctx.rng = np.random.default_rng([seed, i])
            try:
                fn, args, kwargs = make_call(ctx, entry)
            except Exception as e:                  # the generator's own trouble: plain garbage instead
                out.write(json.dumps({"generator_error": i, "entry": entry.name, "error": repr(e)[:200]}) + "\n")
                fn, args, kwargs = make_call_with_garbage(ctx, entry)
            out.write(json.dumps({"call": i, "entry": entry.name, "what": describe(entry, args, kwargs)}) + "\n")
            outcome = "ok"
            try:
                fn(*args, **kwargs)
            except SystemError as e:
                outcome = f"SystemError: {e}"
            except BaseException as e:              # the expected answer to bad arguments
                if isinstance(e, KeyboardInterrupt):
                    raise
                outcome = type(e).__name__
            out.write(json.dumps({"done": i, "outcome": outcome}) + "\n")


@dataclass
class FuzzReport:
    calls: int
    crashes: list[dict]
    hangs: list[dict]
    system_errors: list[dict]
    outcomes: dict[str, int]
    entries: list[str]
    seconds: float
    by_entry: dict[str, dict[str, int]]         # entry -> outcome -> calls
    generator_errors: list[dict]                # calls whose generators raised (garbage was passed instead)


def _read_log(log: Path) -> list[dict]:
    if not log.exists():
        return []
    out = []
    for line in log.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def run(calls: int, seed: int = 0, frank_path: Optional[str] = None, python: str = sys.executable,
        env: Optional[dict] = None) -> FuzzReport:
    """Runs `calls` fuzz calls in worker subprocesses; a crash or hang restarts after the call."""
    from totalcapture import _core as core
    entries = public_entries(core)
    t0 = time.perf_counter()
    crashes, hangs, system_errors, outcomes, by_entry, generator_errors = [], [], [], {}, {}, []
    first = 0
    with tempfile.TemporaryDirectory() as tmp:
        while first < calls:
            log = Path(tmp) / f"log_{first}.jsonl"
            cmd = [python, __file__, "--worker", "--seed", str(seed), "--first", str(first), "--calls", str(calls),
                   "--log", str(log)] + (["--frank", frank_path] if frank_path else [])
            proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
            last_len, last_change, hung = 0, time.time(), False
            while proc.poll() is None:
                time.sleep(0.2)
                size = log.stat().st_size if log.exists() else 0
                if size != last_len:
                    last_len, last_change = size, time.time()
                elif time.time() - last_change > HANG_SECONDS:
                    proc.kill()
                    hung = True
            stderr = proc.stderr.read().decode(errors="replace")[-2000:]
            proc.stderr.close()
            records = _read_log(log)
            started = [r for r in records if "call" in r]
            generator_errors += [r for r in records if "generator_error" in r]
            done = {r["done"]: r["outcome"] for r in records if "done" in r}
            for r in started:
                if r["call"] in done:
                    kind = done[r["call"]].split(":")[0]
                    outcomes[kind] = outcomes.get(kind, 0) + 1
                    per = by_entry.setdefault(r["entry"], {})
                    per[kind] = per.get(kind, 0) + 1
                    if kind == "SystemError":
                        system_errors.append({**r, "outcome": done[r["call"]]})
            last = started[-1] if started else None
            if proc.returncode == 0 and (last is None or last["call"] in done):
                break
            if last is None or last["call"] in done:
                raise RuntimeError(f"fuzz worker failed outside a call (exit {proc.returncode}):\n{stderr}")
            record = {**last, "returncode": proc.returncode, "stderr": stderr[-500:]}
            (hangs if hung else crashes).append(record)
            first = last["call"] + 1
    return FuzzReport(calls=calls, crashes=crashes, hangs=hangs, system_errors=system_errors, outcomes=outcomes,
                      entries=[e.name for e in entries], seconds=time.perf_counter() - t0, by_entry=by_entry,
                      generator_errors=generator_errors)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frank", help="stitched model (default: the built frank.tcm)")
    ap.add_argument("--worker", action="store_true")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--log", type=Path)
    args = ap.parse_args()
    if args.worker:
        worker(args.seed, args.first, args.calls, args.log, args.frank)
        return
    frank = args.frank
    if frank is None:
        from totalcapture.model.builder.build import build_models
        frank = str(build_models(progress=False)["frank"])
    r = run(args.calls, args.seed, frank)
    print(f"{r.calls} calls over {len(r.entries)} entries in {r.seconds:.1f} s: {len(r.crashes)} crashes, "
          f"{len(r.hangs)} hangs, {len(r.system_errors)} SystemErrors")
    print("outcomes:", json.dumps(dict(sorted(r.outcomes.items(), key=lambda kv: -kv[1]))))
    for c in r.crashes + r.hangs + r.system_errors + r.generator_errors:
        print(json.dumps(c)[:600])
    for name in sorted(r.by_entry):
        if not name.split(".")[0].endswith("Options") or "(" in name:
            print(f"  {name}: {r.by_entry[name]}")
    missing = unknown_parameters(public_entries(__import__("totalcapture._core", fromlist=["_core"])))
    if missing:
        print("parameters without a generator:", missing)


if __name__ == "__main__":
    main()
