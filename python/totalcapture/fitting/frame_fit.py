"""`fit_frame`: fit a model, Frank (stitched) or Adam (learned), to one frame of 3D keypoints.

Keypoints come per convention as an (N, 4) array of x, y, z (metres), confidence; NaN or a
confidence of 0 marks a missing point. The C++ core does the fitting (Ceres, analytic
Jacobians) with its own options (`FitOptions`, bound from C++); this module checks the input,
names what is wrong, and packages the result.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping, Optional

import numpy as np

from ..model.adam_model import AdamModel
from ..model.frank_model import FrankModel
from .._core import FitOptions, TrackOptions
from .cloud_input import cloud_arrays
from .fit_error import FitError
from .input_check import check_keypoints
from ..model.keypoint_regressors import keypoint_regressors, regress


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
    warnings: list = field(default_factory=list)   # input_changes, then the checks' (docs/reliability.md) and e.g. a cloud that could not be used
    input_changes: list = field(default_factory=list)   # what the fit changed about the keypoints: hands given on the wrong side
    checks: dict = field(default_factory=dict)   # the plausibility checks' measures (cpp/solver/result_check.h)
    flow: Optional[dict] = None             # tracking: per view, the flow targets used and their mean distance (px) before and after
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


def _core_of(model: FrankModel | AdamModel):
    """The C++ model behind `model` (Frank's or Adam's), loaded once from its file."""
    from .. import _core
    core = getattr(model, "_core_model", None)
    if core is None:
        if not model.metadata.get("path"):
            raise ValueError("model: load the model with FrankModel.load(path) or AdamModel.load(path) to fit it")
        load = _core.AdamModel.load if isinstance(model, AdamModel) else _core.FrankModel.load
        core = load(str(model.metadata["path"]))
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
    kp = check_keypoints(model, keypoints)
    x = _core_of(model).closed_form_start(_core_sets(model, kp))
    return None if x is None else np.asarray(x)


def fit_frame(model: FrankModel | AdamModel, keypoints: Mapping[str, np.ndarray], options: Optional[FitOptions] = None,
              initial: Optional[np.ndarray] = None, cloud=None) -> FitResult:
    """Fit one frame with Frank or Adam (the same staged solver; Adam has no seams). `initial` (a previous frame's params) makes a warm start when
    options.warm_start is set; otherwise the fit starts from the rest pose. `cloud` (a
    `PointCloud` or an (N, 3) array, metres) adds ICP after the keypoint stages (options.icp);
    a cloud that cannot be used leaves the keypoint fit, with a warning in result.warnings."""
    from .. import _core
    opts = options or FitOptions()
    kp = check_keypoints(model, keypoints)
    core = _core_of(model)
    sets = _core_sets(model, kp)
    warnings: list[str] = []
    x0 = model.zero_params() if initial is None else initial      # the core checks it, by name
    t0 = time.perf_counter()
    core_cloud = None
    if cloud is not None:
        core_cloud, cloud_warnings = cloud_arrays(cloud)
        warnings += cloud_warnings
    try:
        r = core.fit(sets, x0, opts, cloud=core_cloud)
    except _core.FitError as e:
        raise FitError(_fit_error_text(e)) from None
    return _fit_result(r, kp, core, warnings, t0)


def _fit_error_text(e: Exception) -> str:
    """The core's FitError in the words of the keypoints argument."""
    return str(e) if str(e).startswith("keypoints") else f"keypoints: {e}"


def _fit_result(r: dict, kp: Mapping[str, np.ndarray], core, warnings: list[str], t0: float) -> FitResult:
    """The core's result as a FitResult; `warnings` so far (the cloud's)."""
    params = np.asarray(r["params"])
    warnings += list(r["warnings"])
    icp = None
    if "icp" in r:
        icp = dict(r["icp"])
        warnings = warnings + list(icp["warnings"])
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
                     icp=icp, warnings=changes + warnings, input_changes=changes, checks=dict(r["checks"]),
                     flow=r.get("flow"))


def track_frame(model: FrankModel, keypoints: Mapping[str, np.ndarray], previous: np.ndarray, *,
                before_previous: Optional[np.ndarray] = None, seconds_since_previous: float = 1 / 30,
                seconds_before_previous: float = 1 / 30, hold_identity: bool = True, flow: Optional[dict] = None,
                options: Optional[FitOptions] = None, track: Optional[TrackOptions] = None,
                cloud=None) -> FitResult:
    """Track one frame of a sequence (METHOD.md 5): the fit warm-started from `previous` (this
    person's last fit), pulled towards the constant-velocity prediction from `before_previous`,
    with the flow targets of every view (`flow`: {cameras, vertices, camera, targets}, see
    tracking/flow_targets.py) and, with `cloud`, ICP. result.flow reports each view's targets."""
    from .. import _core
    kp = check_keypoints(model, keypoints)
    core = _core_of(model)
    t0 = time.perf_counter()
    warnings: list[str] = []
    core_cloud = None
    if cloud is not None:
        core_cloud, warnings = cloud_arrays(cloud)
    try:
        r = _core.track_frame(core, _core_sets(model, kp), previous, before_previous,
                              seconds_since_previous, seconds_before_previous, hold_identity, flow,
                              options or FitOptions(), track or TrackOptions(), core_cloud)
    except _core.FitError as e:
        raise FitError(_fit_error_text(e)) from None
    return _fit_result(r, kp, core, warnings, t0)


def posed_vertices(model: FrankModel, params: np.ndarray) -> np.ndarray:
    """(N_U, 3) the unified mesh at `params`, posed by the C++ core (as FitResult.vertices)."""
    return np.asarray(_core_of(model).forward(np.asarray(params, dtype=np.float64)))


def model_keypoints(model: FrankModel, params: np.ndarray, conventions=None) -> dict[str, np.ndarray]:
    """Keypoints of the posed model in each convention (metres)."""
    regs = keypoint_regressors(model)
    verts = model.forward(params)
    return {n: regress(regs[n], verts) for n in (conventions or regs)}
