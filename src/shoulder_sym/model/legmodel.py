"""The general four-leg model: attachment points a_i, p_i and sensor offsets o_i.

Leg i joins the base point a_i (base frame) to the moving point p_i (moving frame), both
relative to the rotation centre, and its sensor reads rho_i = |S p_i - a_i| + o_i (m).
The paper's symmetric shoulder is the case a_i = A_i - l_p e_z (eq 1), p_1 = p_2 = P_1,
p_3 = p_4 = P_2 (eq 2), o = 0 (derivation/legmodel.py proves it reduces to eq 8).
The 28 parameters are ordered base.ravel(), platform.ravel(), offset everywhere
(generated code, covariances, JSON).
"""

from __future__ import annotations

import json
from functools import cache

import numpy as np

from shoulder_sym._arrays import is_real_number
from shoulder_sym.errors import GeometryError, InputError
from shoulder_sym.generated import kinematics as gen
from shoulder_sym.model.geometry import Coefficients, Geometry

_AXES = ("x", "y", "z")
#: Names of the 28 parameters in their fixed order (m): a1x..a4z, p1x..p4z, o1..o4.
PARAMETER_NAMES = tuple(f"a{i}{ax}" for i in range(1, 5) for ax in _AXES) + tuple(
    f"p{i}{ax}" for i in range(1, 5) for ax in _AXES) + tuple(f"o{i}" for i in range(1, 5))
N_PARAMETERS = 28
JSON_SCHEMA = "shoulder-sym/legmodel/1"
#: A model whose leg Jacobian at home has sigma_min / sigma_max below this cannot
#: determine the orientation (a point on the rotation centre, coincident legs, ...).
MIN_HOME_RCOND = 1e-6


def _array(x, name: str, shape: tuple) -> np.ndarray:
    try:
        arr = np.asarray(x)
    except Exception as exc:
        raise GeometryError(f"LegModel.{name} must be an array of shape {shape} in m; "
                            f"could not convert: {exc}") from None
    if arr.dtype == object or arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.number) \
            or np.issubdtype(arr.dtype, np.complexfloating):
        raise GeometryError(f"LegModel.{name} must be real numbers (m); got dtype {arr.dtype}")
    if arr.shape != shape:
        raise GeometryError(f"LegModel.{name} must have shape {shape} (m); got {arr.shape}")
    arr = np.array(arr, dtype=np.float64)
    if not np.all(np.isfinite(arr)):
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise GeometryError(f"LegModel.{name} must be finite; got {arr[bad]!r} at {bad}")
    arr.setflags(write=False)
    return arr


class LegModel:
    """General leg model: ``base`` (4, 3) a_i in the base frame, ``platform`` (4, 3) p_i in
    the moving frame, ``offset`` (4,) sensor zero offsets o_i (default 0), all in m and
    relative to the rotation centre.  Immutable; validated like :class:`Geometry`
    (GeometryError naming the problem)."""

    __slots__ = ("base", "platform", "offset")

    def __init__(self, base, platform, offset=None):
        b = _array(base, "base", (4, 3))
        p = _array(platform, "platform", (4, 3))
        o = _array(np.zeros(4) if offset is None else offset, "offset", (4,))
        for name, pts in (("base", b), ("platform", p)):
            norms = np.linalg.norm(pts, axis=1)
            if np.any(norms == 0):
                raise GeometryError(f"LegModel.{name} point {int(np.argmin(norms)) + 1} is at "
                                    "the rotation centre")
        d = np.linalg.norm(p - b, axis=1)
        if np.any(d - np.abs(o) <= 0):
            k = int(np.argmin(d - np.abs(o)))
            raise GeometryError(f"LegModel leg {k + 1}: |offset| {o[k]!r} m is not below the "
                                f"home leg length {d[k]!r} m")
        object.__setattr__(self, "base", b)
        object.__setattr__(self, "platform", p)
        object.__setattr__(self, "offset", o)
        J = np.asarray(gen.legmodel_ik_jacobian(*self.parameters.tolist(), 0.0, 0.0, 0.0))
        sv = np.linalg.svd(J, compute_uv=False)
        if not sv[-1] > MIN_HOME_RCOND * sv[0]:
            raise GeometryError("LegModel: the legs cannot determine the orientation at home "
                                f"(leg Jacobian singular values {sv.tolist()} m/rad)")

    def __setattr__(self, name, value):
        raise AttributeError("LegModel is immutable")

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_parameters(cls, parameters) -> LegModel:
        """From the 28-vector (m) in the order base.ravel(), platform.ravel(), offset."""
        x = _array(parameters, "parameters", (N_PARAMETERS,))
        return cls(x[:12].reshape(4, 3), x[12:24].reshape(4, 3), x[24:])

    @classmethod
    def from_geometry(cls, geometry: Geometry) -> LegModel:
        """The paper's symmetric model of ``geometry`` (generated ``legmodel_from_geometry``)."""
        if not isinstance(geometry, Geometry):
            raise InputError(f"geometry must be a Geometry; got {type(geometry).__name__}")
        return cls.from_parameters(gen.legmodel_from_geometry(*geometry.as_tuple()))

    @classmethod
    def paper(cls) -> LegModel:
        """The symmetric model of the paper's coefficients (first of the two mirror
        geometries of :func:`geometry_from_coefficients`; both give the same A-G)."""
        return cls.from_parameters(_paper_parameters())

    # -- views ------------------------------------------------------------------------------
    @property
    def parameters(self) -> np.ndarray:
        """The 28 parameters (m): base.ravel(), platform.ravel(), offset."""
        return np.concatenate([self.base.ravel(), self.platform.ravel(), self.offset])

    def nearest_coefficients(self) -> Coefficients:
        """A-G of the nearest symmetric model: least squares on the squared form
        (rho_i - o_i)^2 = c_i + L_i . vec(S) (generated ``legmodel_nearest_coefficients``)."""
        return Coefficients(*(float(v) for v in
                              gen.legmodel_nearest_coefficients(*self.parameters.tolist())))

    def __eq__(self, other) -> bool:
        return isinstance(other, LegModel) and bool(np.array_equal(self.parameters,
                                                                   other.parameters))

    def __hash__(self) -> int:
        return hash(self.parameters.tobytes())

    def __repr__(self) -> str:
        return (f"LegModel(base={self.base.tolist()!r}, platform={self.platform.tolist()!r}, "
                f"offset={self.offset.tolist()!r})")

    # -- persistence ------------------------------------------------------------------------
    def to_json(self) -> str:
        """JSON text a controller can load with :meth:`from_json` (exact round trip)."""
        return json.dumps({"schema": JSON_SCHEMA, "units": "m",
                           "base": self.base.tolist(), "platform": self.platform.tolist(),
                           "offset": self.offset.tolist()}, indent=2)

    @classmethod
    def from_json(cls, text: str) -> LegModel:
        """Load :meth:`to_json` output; GeometryError naming what is wrong.  Every key
        (base, platform, offset) is required; ``null`` and JSON booleans are refused
        (``true`` is not 1.0 m, ``"offset": null`` is not zero offsets)."""
        try:
            data = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise GeometryError(f"LegModel JSON could not be parsed: {exc}") from None
        if not isinstance(data, dict) or data.get("schema") != JSON_SCHEMA:
            got = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise GeometryError(f"LegModel JSON must have schema {JSON_SCHEMA!r}; got {got!r}")
        if data.get("units") != "m":
            raise GeometryError(f"LegModel JSON units must be 'm'; got {data.get('units')!r}")
        missing = [k for k in ("base", "platform", "offset") if k not in data]
        if missing:
            raise GeometryError(f"LegModel JSON lacks {missing}")
        for k in ("base", "platform", "offset"):
            if data[k] is None:
                raise GeometryError(f"LegModel JSON {k} is null; give the numbers (m)"
                                    + (", e.g. [0, 0, 0, 0] for no offsets" if k == "offset"
                                       else ""))
            if _has_bool(data[k]):
                raise GeometryError(f"LegModel JSON {k} holds a boolean; it must hold "
                                    "numbers (m)")
        return cls(data["base"], data["platform"], data["offset"])


def _has_bool(value) -> bool:
    """True if a parsed JSON value holds a bool at any depth."""
    if isinstance(value, bool):
        return True
    return isinstance(value, list) and any(_has_bool(v) for v in value)


@cache
def _paper_parameters() -> tuple:
    from shoulder_sym.model.geometry import geometry_from_coefficients

    geom = geometry_from_coefficients(Coefficients.paper())[0][0]
    return tuple(float(v) for v in gen.legmodel_from_geometry(*geom.as_tuple()))


def perturbed(model: LegModel, rng: np.random.Generator, attach: float = 1e-3,
              offset: float = 5e-4) -> LegModel:
    """A simulated built robot: every attachment coordinate moved by N(0, attach^2) and
    every offset by N(0, offset^2) (m)."""
    if not isinstance(model, LegModel):
        raise InputError(f"model must be a LegModel; got {type(model).__name__}")
    if not isinstance(rng, np.random.Generator):
        raise InputError(f"rng must be a numpy.random.Generator; got {type(rng).__name__}")
    for name, v in (("attach", attach), ("offset", offset)):
        if not is_real_number(v) or not np.isfinite(float(v)) or float(v) < 0:
            raise InputError(f"{name} must be a finite standard deviation >= 0 (m); "
                             f"got {v!r}")
    x = model.parameters.copy()
    x[:24] += rng.normal(0.0, attach, 24)
    x[24:] += rng.normal(0.0, offset, 4)
    return LegModel.from_parameters(x)

