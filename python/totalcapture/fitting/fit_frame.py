"""`fit_frame`: fit the stitched model (Frank) to one frame of 3D keypoints.

Keypoints come per convention as an (N, 4) array of x, y, z (metres), confidence; NaN or a
confidence of 0 marks a missing point. The C++ core does the fitting (Ceres, analytic
Jacobians); this module checks the input, names what is wrong, and packages the result.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, fields
from typing import Callable, Mapping, Optional

import numpy as np

from ..model.frank_model import FrankModel
from .icp_input import IcpOptions, cloud_arrays
from ..model.keypoint_regressors import keypoint_regressors, regress


class FitError(ValueError):
    """The frame cannot be fitted (too few keypoints, wrong units, unknown convention)."""


@dataclass
class FitOptions:
    """Documented defaults; sigmas are the expected noise, weights are their inverses."""
    body_sigma_m: float = 0.01
    hand_sigma_m: float = 0.005
    face_sigma_m: float = 0.002
    loss: str = "cauchy"               # none, huber or cauchy
    loss_scale_sigmas: float = 10.0    # robust loss scale, in sigmas of the keypoint's group
    seam_sigma_m: float = 0.002    # stiffer seams slow LM down a lot
    seam_pair_step: int = 4        # every k-th pair of each seam ring, weighted to keep its stiffness (1: all)
    body_pose_sigma_rad: float = 0.3   # pull to the rest pose (joints without limits, or range fraction 0); root exempt
    body_pose_range_fraction: float = 0.35  # body pose spread per joint axis: this fraction of its range of motion
    hand_pose_sigma_rad: float = 1.0
    hand_rest_curl: float = 0.3        # hand prior pulls to a relaxed hand: this fraction of each joint's flexion range
    hand_hinge_range_fraction: float = 0.5  # finger hinges: off-axis spread as a fraction of the off-axis half-range
    face_pose_sigma_rad: float = 0.3
    limit_sigma_rad: float = 0.1
    finger_coupling_sigma_rad: float = 0.2   # last finger joint bends ~ratio x the middle one (0: off)
    finger_coupling_ratio: float = 0.67
    identity_sigma: float = 2.0
    expression_sigma: float = 1.0
    expression_bound_weight: float = 30.0
    rigid_iterations: int = 10
    body_iterations: int = 25
    parts_iterations: int = 0         # >0 adds a hands+face stage before the full refinement
    pose_iterations: int = 8          # a stage over every pose with the identities held, before the final one (0: none)
    all_iterations: int = 60
    function_tolerance: float = 1e-3      # final stage: stop at this relative cost change
    body_function_tolerance: float = 1e-4  # body stage
    min_cost_change: float = 1.0           # every stage also stops at a step that gains less (cost = 1/2 sum (r/sigma)^2)
    trust_region_radius: float = 1e4      # LM's first trust region in the parts and final stages
    fix_hand_sides: bool = True           # hands given on the wrong side: swapped, relabelled or left out (result.input_changes says)
    face_identity_components: int = 40  # free face identity components (-1: all 150)
    warm_start: bool = False
    warm_start_hold_identity: bool = True   # tracking: keep the previous frame's identities (METHOD.md 5)
    warm_trust_region_radius: float = 1e4   # LM's first trust region in a warm start (use 0.3 with warm_loss_widen_to_median=0)
    warm_function_tolerance: float = 3e-3   # warm start: stop at this relative cost change
    warm_loss_widen_to_median: float = 1.5  # warm start: a keypoint loss whose median distance is beyond its scale starts at this x the median, then the stated ones (0: off)
    warm_widened_iterations: int = 3        # warm start: steps of a widened first stage (0: all_iterations); the finish refines
    warm_finish_tolerance: float = 1e-3     # warm start: the finish skips a first step that would change the cost by less than this fraction (0: always steps)
    temporal_pose_sigma_rad: float = 0.2    # warm start: every joint angle pulled to the previous frame's (0: off)
    temporal_expression_sigma: float = 0.2  # warm start: every expression pulled to the previous frame's (0: off)
    closed_form_start: bool = True     # cold start: limbs and fingers from the keypoints' bone directions
    num_threads: int = 1
    log_progress: bool = False         # print Ceres' per-iteration log (diagnosis)
    nonmonotonic_steps: bool = False   # LM may accept uphill steps: faster, but it lost hard frames
    split_keypoint_terms: bool = True  # keypoints as residual blocks grouped by their parameters (faster, same fit)
    linear_solver: str = "sparse"      # sparse (block-sparse normal equations) or dense
    final_dense_schur: bool = True     # with "sparse": the cold final stage and ICP solve with dense Schur
    icp: IcpOptions = field(default_factory=IcpOptions)   # used when fit_frame gets a cloud


class _MeshPoser:
    """Poses a result's mesh with the C++ model that fitted it. Shared, never copied: that model
    cannot be pickled or copied (copied and pickled results carry their mesh instead)."""

    def __init__(self, core) -> None:
        self._core = core

    def __call__(self, params: np.ndarray) -> np.ndarray:
        return self._core.forward(params)

    def __copy__(self) -> "_MeshPoser":
        return self

    def __deepcopy__(self, memo) -> "_MeshPoser":
        return self


@dataclass
class FitResult:
    params: np.ndarray                      # (P,) Frank parameter vector
    keypoints: dict[str, np.ndarray]        # convention given -> (N, 3) the model keypoints it was fitted to
    residuals_m: dict[str, np.ndarray]      # convention -> (N,) distance to the target, NaN if missing
    missing: dict[str, int]                 # convention -> missing points (NaN, inf, conf 0)
    term_costs: dict[str, float]
    iterations: dict[str, int]              # per solver stage
    seconds: float
    stages: list = field(default_factory=list)
    icp: Optional[dict] = None              # what ICP did (searches, pairs, timings), with a cloud
    warnings: list = field(default_factory=list)   # input_changes, then e.g. a cloud that could not be used
    input_changes: list = field(default_factory=list)   # what the fit changed about the keypoints: hands given on the wrong side
    _pose: Optional[Callable[[np.ndarray], np.ndarray]] = field(default=None, repr=False, compare=False)
    _vertices: Optional[np.ndarray] = field(default=None, init=False, repr=False, compare=False)

    @property
    def vertices(self) -> np.ndarray:
        """(N_U, 3) fitted unified mesh, metres. Posed on first use (about 1 ms, which tracking
        that keeps only parameters and keypoints does not pay), then kept; a
        `dataclasses.replace` with new params poses them afresh."""
        if self._vertices is None:
            if self._pose is None:
                raise ValueError("FitResult: no vertices, and no model to pose them with")
            self._vertices = np.asarray(self._pose(self.params))
        return self._vertices

    def __getstate__(self) -> dict:
        # Pickled and copied results carry their mesh, not the C++ model that poses it.
        state = dict(self.__dict__)
        if state.get("_pose") is not None:
            state["_vertices"] = self.vertices
        state["_pose"] = None
        return state

    def block(self, model: FrankModel, name: str) -> np.ndarray:
        return self.params[model.block(name)]


def _check_keypoints(model: FrankModel, keypoints: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Conventions, sizes and plausible extents come from the model file (its keypoint tables)."""
    regs = keypoint_regressors(model)
    known = sorted(regs)
    out = {}
    if not keypoints:
        raise FitError("keypoints: no convention given")
    for name, value in keypoints.items():
        if name not in regs:
            raise FitError(f"keypoints: unknown convention {name!r}; known: {', '.join(known)}")
        a = np.asarray(value, dtype=np.float64)
        n = len(regs[name][0]) - 1
        if a.shape != (n, 4):
            raise FitError(f"keypoints[{name}]: expected shape ({n}, 4) (x, y, z, confidence), got {a.shape}")
        a = a.copy()
        bad = ~np.isfinite(a).all(axis=1) | ~(a[:, 3] > 0)
        a[bad] = np.nan                         # NaN, inf and confidence <= 0 are missing
        good = a[~bad, :3]
        if len(good) >= 2:
            extent = float(np.linalg.norm(good.max(0) - good.min(0)))
            lo, hi = model.keypoint_info[name]["extent_m"]
            if extent > 20 * hi:
                raise FitError(f"keypoints[{name}]: spread over {extent:.1f} units; keypoints must be in "
                               f"metres (these look like centimetres or millimetres: divide by 100 or 1000)")
            if extent < lo / 20:
                raise FitError(f"keypoints[{name}]: spread over only {extent:.4f} units; keypoints must be in "
                               f"metres (these look like they were divided by 100 too many times)")
        out[name] = a
    return out


def _core_of(model: FrankModel):
    """The C++ model behind `model`, loaded once from its file."""
    from .. import _core
    core = getattr(model, "_core_model", None)
    if core is None:
        if not model.metadata.get("path"):
            raise ValueError("model: load the stitched model with FrankModel.load(path) to fit it")
        core = _core.FrankModel.load(str(model.metadata["path"]))
        model._core_model = core
    return core


def _core_sets(model: FrankModel, kp: Mapping[str, np.ndarray]) -> list[dict]:
    """Checked keypoints as the core's keypoint sets (regressor, targets, confidences, group)."""
    regs = keypoint_regressors(model)
    sets = []
    for name, a in kp.items():
        indptr, ids, w = regs[name]
        info = model.keypoint_info[name]
        sets.append({"name": name, "group": info["group"], "indptr": indptr, "ids": ids,
                     "weights": w, "targets": np.nan_to_num(a[:, :3], nan=0.0),
                     "confidences": np.where(np.isnan(a[:, 3]), 0.0, a[:, 3]), "torso": info["torso"]})
    return sets


def start_pose(model: FrankModel, keypoints: Mapping[str, np.ndarray]) -> Optional[np.ndarray]:
    """The parameters a cold fit starts from (`FitOptions.closed_form_start`): the torso placed by
    Kabsch, each arm by two-bone inverse kinematics (the elbow bent about its hinge, the hand's
    turn about the forearm given to the forearm), the legs and fingers by their bone directions;
    the rest at rest. None when fewer than 3 of the shoulders and hips are seen. A cold fit also
    settles the hands' sides first and holds unseen hands relaxed; this is the start alone."""
    kp = _check_keypoints(model, keypoints)
    x = _core_of(model).closed_form_start(_core_sets(model, kp))
    return None if x is None else np.asarray(x)


def fit_frame(model: FrankModel, keypoints: Mapping[str, np.ndarray], options: Optional[FitOptions] = None,
              initial: Optional[np.ndarray] = None, cloud=None) -> FitResult:
    """Fit one frame. `initial` (a previous frame's params) makes a warm start when
    options.warm_start is set; otherwise the fit starts from the rest pose. `cloud` (a
    `PointCloud` or an (N, 3) array, metres) adds ICP after the keypoint stages (options.icp);
    a cloud that cannot be used leaves the keypoint fit, with a warning in result.warnings."""
    from .. import _core
    opts = options or FitOptions()
    kp = _check_keypoints(model, keypoints)
    core = _core_of(model)
    sets = _core_sets(model, kp)
    o = {f.name: getattr(opts, f.name) for f in fields(opts) if f.name != "icp"}  # asdict deep-copies: 0.3 ms
    x0 = model.zero_params() if initial is None else np.asarray(initial, dtype=np.float64)
    t0 = time.perf_counter()
    warnings: list[str] = []
    core_cloud = None
    if cloud is not None:
        core_cloud, warnings = cloud_arrays(cloud)
    try:
        if core_cloud is None:
            r = core.fit(sets, x0, o)
        else:
            r = core.fit(sets, x0, o, cloud=core_cloud, icp=opts.icp.core_dict())
    except _core.FitError as e:
        raise FitError(f"keypoints: {e}") from None
    params = np.asarray(r["params"])
    icp = None
    if "icp" in r:
        icp = dict(r["icp"])
        warnings += list(icp["warnings"])
        if not icp["applied"]:              # the keypoint fit stands; say why
            if icp["skipped_reason"] and icp["skipped_reason"] not in warnings:
                warnings.append(f"cloud: ICP not applied: {icp['skipped_reason']}")
            icp = None
    changes = list(r["input_changes"])
    # Under the names given, in the order given; a hand given on the wrong side is fitted to the
    # hand `input_changes` names.
    fitted = {n: np.asarray(r["keypoint_positions"][n]) for n in kp}
    resid = {n: np.asarray(r["keypoint_distances"][n]) for n in kp}   # NaN where missing
    return FitResult(params=params, keypoints=fitted, residuals_m=resid, _pose=_MeshPoser(core),
                     missing={n: int(np.isnan(a).sum()) for n, a in resid.items()},
                     term_costs=dict(r["term_costs"]),
                     iterations={s["name"]: s["iterations"] for s in r["stages"]},
                     seconds=time.perf_counter() - t0, stages=list(r["stages"]),
                     icp=icp, warnings=changes + warnings, input_changes=changes)


def model_keypoints(model: FrankModel, params: np.ndarray, conventions=None) -> dict[str, np.ndarray]:
    """Keypoints of the posed model in each convention (metres)."""
    regs = keypoint_regressors(model)
    verts = model.forward(params)
    return {n: regress(regs[n], verts) for n in (conventions or regs)}
