"""MakeHuman macro modifiers: phenotype sliders -> weighted sum of macro targets.

MakeHuman shapes a whole human from a few sliders in [0,1] (gender, age, muscle, weight, height,
proportions, race mix, cup size, firmness). Each slider maps piecewise-linearly onto the weights
of two neighbouring labels (``mpfb2/targets/macrodetails/macro.json`` "parts", e.g. age 0.75 ->
young 0.5, old 0.5); a combined target such as
``universal-female-young-averagemuscle-maxweight`` is weighted by the product of the weights of
the labels in its name. This is MPFB2's rule (TargetService.
calculate_target_stack_from_macro_info_dict) with four stated differences:

1. race proportions are normalised to sum 1 (MPFB leaves that to its UI);
2. weights are not rounded to 4 decimals;
3. the default weight cutoff is 1e-3, not MPFB's 0.01: a dropped target moves vertices by at
   most 1e-3 x its size (tens of microns), while MPFB's padded bounds would otherwise drag in
   dozens of targets at weights 1e-5..1e-20. ``cutoff=0`` gives the exact piecewise-linear map;
4. breast targets are weighted by the female weight too, as in MakeHuman 1.x (MPFB leaves the
   gender factor out, which puts full breast targets on a gender-1 male).

Target sets (paths relative to anny/data, under ``mpfb2/targets/``):

- ``macrodetails/<race>-<gender>-<age>``
- ``macrodetails/universal-<gender>-<age>-<muscle>-<weight>``
- ``macrodetails/height/<gender>-<age>-<muscle>-<weight>-<min|max>height``
- ``macrodetails/proportions/<gender>-<age>-<muscle>-<weight>-<uncommon|ideal>proportions``
  (no baby files exist, so babies get none)
- ``breast/female-<age>-<muscle>-<weight>-<cup>-<firmness>``; averagecup-averagefirmness (the
  reference shape) and babies are excluded as in MPFB. At the default cupsize = firmness = 0.5
  every other combination weighs <= 2e-4, under the cutoff, so breast targets only act once
  cupsize or firmness leave 0.5; ``include_breast=False`` drops them entirely.

MPFB's padded bounds (-0.01 .. 1.01, 0.49999 ..) mean gender 0 gives female 0.990 / male
0.010, not 1 / 0, and a slider at 0.5 leaves ~1e-5 on the upper label. Height and proportions
have a dead zone around 0.5 (no target at all).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Optional

import numpy as np

from .base_mesh import N_BODY_VERTICES, N_VERTICES
from .source import AssetError, AssetSource
from .targets import TARGETS_DIR, Target, read_target

MACRO_JSON = f"{TARGETS_DIR}/macrodetails/macro.json"
RACES = ("african", "asian", "caucasian")

#: Copy of macro.json "macrotargets" parts: variable -> [(lowest, highest, low, high)].
#: ``load_macro_parts(source)`` reads the file; a test checks they agree.
MACRO_PARTS = {
    "gender": [(-0.01, 1.01, "female", "male")],
    "age": [(-0.01, 0.1874998, "baby", "child"), (0.1874999, 0.49998, "child", "young"),
            (0.49999, 1.01, "young", "old")],
    "muscle": [(-0.01, 0.49998, "minmuscle", "averagemuscle"),
               (0.49999, 1.01, "averagemuscle", "maxmuscle")],
    "weight": [(-0.01, 0.49998, "minweight", "averageweight"),
               (0.49999, 1.01, "averageweight", "maxweight")],
    "proportions": [(-0.01, 0.4999, "uncommonproportions", ""),
                    (0.50, 1.01, "", "idealproportions")],
    "height": [(-0.01, 0.49, "minheight", ""), (0.51, 1.01, "", "maxheight")],
    "cupsize": [(-0.01, 0.49998, "mincup", "averagecup"),
                (0.49999, 1.01, "averagecup", "maxcup")],
    "firmness": [(-0.01, 0.4998, "minfirmness", "averagefirmness"),
                 (0.4999, 1.01, "averagefirmness", "maxfirmness")],
}

# MakeHuman's age mapping (human.py): 0 -> 1 y, 0.5 -> 25 y, 1 -> 90 y, linear in between.
MIN_AGE_YEARS, MID_AGE_YEARS, MAX_AGE_YEARS = 1.0, 25.0, 90.0


def age_value_to_years(age: float) -> float:
    """MakeHuman age slider -> years (0.1875 = 10 y, 0.5 = 25 y, 0.8462 = 70 y)."""
    if age < 0.5:
        return MIN_AGE_YEARS + 2.0 * (MID_AGE_YEARS - MIN_AGE_YEARS) * age
    return MID_AGE_YEARS + 2.0 * (MAX_AGE_YEARS - MID_AGE_YEARS) * (age - 0.5)


def age_years_to_value(years: float) -> float:
    """Inverse of :func:`age_value_to_years`, clamped to [0, 1]."""
    if years < MID_AGE_YEARS:
        v = (years - MIN_AGE_YEARS) / (2.0 * (MID_AGE_YEARS - MIN_AGE_YEARS))
    else:
        v = 0.5 + (years - MID_AGE_YEARS) / (2.0 * (MAX_AGE_YEARS - MID_AGE_YEARS))
    return float(min(max(v, 0.0), 1.0))


@dataclass(frozen=True)
class Phenotype:
    """MakeHuman macro sliders, all in [0,1]; defaults are MakeHuman's neutral human."""

    gender: float = 0.5        #: 0 female .. 1 male
    age: float = 0.5           #: 0.5 = 25 years (see age_value_to_years)
    muscle: float = 0.5
    weight: float = 0.5
    height: float = 0.5
    proportions: float = 0.5   #: <0.5 uncommon, >0.5 ideal
    african: float = 1.0 / 3.0
    asian: float = 1.0 / 3.0
    caucasian: float = 1.0 / 3.0
    cupsize: float = 0.5       #: breast targets only
    firmness: float = 0.5      #: breast targets only

    def race(self) -> dict:
        """Race proportions normalised to sum 1 (equal thirds if all are 0)."""
        r = np.array([max(self.african, 0.0), max(self.asian, 0.0), max(self.caucasian, 0.0)])
        s = r.sum()
        r = r / s if s > 0 else np.full(3, 1.0 / 3.0)
        return dict(zip(RACES, r.tolist()))

    def as_dict(self) -> dict:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    def with_(self, **kw) -> "Phenotype":
        """Copy with some sliders changed."""
        return replace(self, **kw)

    @property
    def age_years(self) -> float:
        return age_value_to_years(self.age)


def load_macro_parts(source: AssetSource) -> dict:
    """Read macro.json into the :data:`MACRO_PARTS` layout."""
    data = source.read_json(MACRO_JSON)["macrotargets"]
    return {var: [(float(p["lowest"]), float(p["highest"]), p["low"], p["high"])
                  for p in spec["parts"]] for var, spec in data.items()}


def label_weights(variable: str, value: float, parts: Optional[dict] = None) -> list:
    """[(label, weight)] for one slider: inside a part (strict bounds, as MPFB) the low label
    gets 1 - t and the high label t, t = (value - lowest) / (highest - lowest). Empty labels
    (the implicit "average" of height/proportions) are dropped."""
    out = []
    for lowest, highest, low, high in (parts or MACRO_PARTS)[variable]:
        if lowest < value < highest:
            t = (value - lowest) / (highest - lowest)
            if low:
                out.append((low, 1.0 - t))
            if high:
                out.append((high, t))
    return out


def macro_target_weights(phenotype: Phenotype, parts: Optional[dict] = None,
                         cutoff: float = 1e-3, include_breast: bool = True) -> dict:
    """{target path relative to anny/data: weight} for a phenotype (weights > ``cutoff``)."""
    c = {v: label_weights(v, float(getattr(phenotype, v)), parts)
         for v in ("gender", "age", "muscle", "weight", "proportions", "height", "cupsize",
                   "firmness")}
    md = f"{TARGETS_DIR}/macrodetails"
    out: dict = {}

    def put(path: str, w: float) -> None:
        if w > cutoff:
            out[path] = out.get(path, 0.0) + w

    for race, rw in phenotype.race().items():
        if rw <= 0.0:
            continue
        for a, aw in c["age"]:
            for g, gw in c["gender"]:
                put(f"{md}/{race}-{g}-{a}.target.gz", rw * gw * aw)
    for g, gw in c["gender"]:
        for a, aw in c["age"]:
            for m, mw in c["muscle"]:
                for wl, ww in c["weight"]:
                    base = gw * aw * mw * ww
                    put(f"{md}/universal-{g}-{a}-{m}-{wl}.target.gz", base)
                    for h, hw in c["height"]:
                        put(f"{md}/height/{g}-{a}-{m}-{wl}-{h}.target.gz", base * hw)
                    if a != "baby":
                        for p, pw in c["proportions"]:
                            put(f"{md}/proportions/{g}-{a}-{m}-{wl}-{p}.target.gz", base * pw)
    female = dict(c["gender"]).get("female", 0.0)
    if include_breast and female > 0.0:
        for a, aw in c["age"]:
            if a == "baby":
                continue
            for m, mw in c["muscle"]:
                for wl, ww in c["weight"]:
                    for cu, cw in c["cupsize"]:
                        for f, fw in c["firmness"]:
                            if cu == "averagecup" and f == "averagefirmness":
                                continue
                            put(f"{TARGETS_DIR}/breast/female-{a}-{m}-{wl}-{cu}-{f}.target.gz",
                                female * aw * mw * ww * cw * fw)
    return out


class TargetCache:
    """Loads each target once and keeps it sparse (ids, deltas): 352 macro targets would take
    160 MB dense, sparse they take a fraction of that."""

    def __init__(self, source: AssetSource):
        self.source = source
        self._targets: dict = {}

    def get(self, rel: str) -> Target:
        """The target at ``rel`` (metres, Z up), read on first use."""
        t = self._targets.get(rel)
        if t is None:
            t = read_target(self.source, rel)
            self._targets[rel] = t
        return t

    def dense(self, rel: str, n_vertices: int = N_VERTICES) -> np.ndarray:
        """(V,3) dense copy of one target."""
        return self.get(rel).dense(n_vertices)

    def preload(self, rels) -> None:
        for r in rels:
            self.get(r)

    def __len__(self) -> int:
        return len(self._targets)

    @property
    def nbytes(self) -> int:
        return sum(t.ids.nbytes + t.deltas.nbytes for t in self._targets.values())


def combine_targets(cache: TargetCache, weights: dict,
                    n_vertices: int = N_VERTICES) -> np.ndarray:
    """(V,3) sum of weight * target over ``weights`` (target ids are unique per file)."""
    out = np.zeros((n_vertices, 3))
    for rel, w in weights.items():
        t = cache.get(rel)
        out[t.ids] += w * t.deltas
    return out


def macro_delta(source: AssetSource, phenotype: Phenotype,
                cache: Optional[TargetCache] = None, **kw) -> np.ndarray:
    """(19158,3) displacement of the base mesh for ``phenotype`` (metres, Z up).

    Keyword arguments go to :func:`macro_target_weights`. A missing target file is an error.
    """
    cache = cache if cache is not None else TargetCache(source)
    weights = macro_target_weights(phenotype, **kw)
    missing = [r for r in weights if r not in cache._targets and not source.exists(r)]
    if missing:
        raise AssetError(f"{source.path}: macro targets missing: {missing[:3]}")
    return combine_targets(cache, weights)


def stature(vertices: np.ndarray) -> float:
    """Standing height (m): vertical extent of the skin (vertices 0..13379), rest pose."""
    z = np.asarray(vertices)[:N_BODY_VERTICES, 2]
    return float(z.max() - z.min())


#: Measured on hm08 (any gender/age/weight): stature rises 1.445 m per unit of the height slider
#: above 0.51 (maxheight) and 0.733 m per unit below 0.49 (minheight); flat in between.
HEIGHT_SLOPE_UP_M = 1.445
HEIGHT_SLOPE_DOWN_M = 0.733


def height_value_for_offset(offset_m: float) -> float:
    """Height slider that changes stature by ``offset_m`` from the slider-0.5 stature."""
    if offset_m >= 0.0:
        return float(min(0.51 + offset_m / HEIGHT_SLOPE_UP_M, 1.0))
    return float(max(0.49 + offset_m / HEIGHT_SLOPE_DOWN_M, 0.0))


def sample_phenotype(rng: np.random.Generator, age_years: tuple = (25.0, 70.0),
                     gender: str = "bimodal", height_sd_m: float = 0.07,
                     breast: bool = False) -> Phenotype:
    """Draw a plausible adult.

    - age: uniform in ``age_years`` (default 25-70 y, i.e. slider 0.5-0.846);
    - gender: "bimodal" = uniform in [0, 0.15] or [0.85, 1] (45% each) and 10% in between,
      or "uniform" on [0,1];
    - height: stature offset ~ N(0, ``height_sd_m``) around the slider-0.5 stature (female
      1.59 m, male 1.73 m), mapped through the measured slopes; a uniform slider would give
      1.23-2.44 m, far outside adult ranges;
    - muscle, weight: Beta(2,2) on [0,1]; proportions 0.25 + 0.75 Beta(2,2);
    - race: flat Dirichlet on the simplex;
    - cupsize/firmness: Beta(2,2) if ``breast`` else left at the neutral 0.5 (no breast target).
    """
    lo, hi = age_years
    age = age_years_to_value(float(rng.uniform(lo, hi)))
    if gender == "uniform":
        g = float(rng.uniform())
    elif gender == "bimodal":
        u = rng.uniform()
        if u < 0.45:
            g = float(rng.uniform(0.0, 0.15))
        elif u < 0.9:
            g = float(rng.uniform(0.85, 1.0))
        else:
            g = float(rng.uniform(0.15, 0.85))
    else:
        raise ValueError(f"gender must be 'bimodal' or 'uniform', not {gender!r}")
    h = height_value_for_offset(float(rng.normal(0.0, height_sd_m)))
    b = lambda: float(rng.beta(2.0, 2.0))  # noqa: E731
    race = rng.dirichlet(np.ones(3))
    return Phenotype(gender=g, age=age, muscle=b(), weight=b(), height=h,
                     proportions=0.25 + 0.75 * b(),
                     african=float(race[0]), asian=float(race[1]), caucasian=float(race[2]),
                     cupsize=b() if breast else 0.5, firmness=b() if breast else 0.5)
