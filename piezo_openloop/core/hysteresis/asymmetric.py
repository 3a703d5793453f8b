"""Asymmetric hysteresis: Kuhnen's modified Prandtl-Ishlinskii model (Kuhnen 2003).

docs/models.md s.2 "Asymmetric loops"::

    y = offset + S[ P[x] ],   S[v] = sum_j s_j d_{h_j}(v)

with P a PI model (:class:`PrandtlIshlinskii`, carrying its own offset) and S a memoryless
superposition of one-sided dead zones d_h (:func:`.play.dead_zone_operator`), thresholds
h_{-m} < ... < h_{-1} < h_0 = 0 < h_1 < ... < h_{m+}.  S bends the rising and falling
branches differently, which a plain PI (point-symmetric loops) cannot do.

S is strictly increasing iff its cumulative slopes, summed outwards from h_0 on each side,
are all > 0; its inverse is then again a dead-zone superposition (same formula as the PI
inverse, applied on each side):  h'_j = S(h_j),  s'_0 = 1/s_0,
s'_j = -s_j / (Sigma_j Sigma_{j-1}) with Sigma_j the cumulative slope on that side.
The inverse model is x = P^-1[ S^-1[ y - offset ] ] (:class:`ModifiedPrandtlIshlinskiiInverse`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.identification import _check_xy, fit_percent
from piezo_openloop.core.hysteresis.play import _as_1d, play_operator_matrix
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii, _check_type

ArrayLike = Sequence[float] | np.ndarray


class DeadZoneSuperposition:
    """Memoryless S(v) = sum_j s_j d_{h_j}(v) (Kuhnen 2003); unit of v -> unit of output.

    ``thresholds`` strictly increasing and containing 0.0 exactly once; ``weights`` one
    per threshold.  Raises ValueError unless S is strictly increasing (cumulative slopes
    outward from 0 all > 0).
    """

    def __init__(self, thresholds: ArrayLike, weights: ArrayLike) -> None:
        h = _as_1d(thresholds, "dead_zone thresholds").copy()
        s = _as_1d(weights, "dead_zone weights").copy()
        if h.shape != s.shape:
            raise ValueError("dead_zone weights must have one entry per threshold")
        if not (np.all(np.isfinite(h)) and np.all(np.isfinite(s))):
            raise ValueError("dead_zone thresholds and weights must be finite")
        if np.any(np.diff(h) <= 0):
            raise ValueError("dead_zone thresholds must be strictly increasing")
        zero = np.nonzero(h == 0.0)[0]
        if zero.size != 1:
            raise ValueError("dead_zone thresholds must contain 0.0 (the linear part)")
        self.thresholds = h
        self.weights = s
        k0 = int(zero[0])
        self._k0 = k0
        pos = np.cumsum(s[k0:])
        neg = s[k0] + np.cumsum(s[:k0][::-1])
        if np.any(pos <= 0) or np.any(neg <= 0):
            raise ValueError(
                "dead_zone weights: a cumulative slope is <= 0, S is not strictly increasing"
            )
        self._s0 = float(s[k0])
        self._hp = [float(v) for v in h[k0 + 1 :]]
        self._sp = [float(v) for v in s[k0 + 1 :]]
        self._hn = [float(v) for v in h[:k0][::-1]]  # nearest zero first
        self._sn = [float(v) for v in s[:k0][::-1]]

    def __call__(self, v: float) -> float:
        """Scalar evaluation (Python floats, for ``step``)."""
        y = self._s0 * v
        if v > 0.0:
            for h, s in zip(self._hp, self._sp, strict=True):
                if v <= h:
                    break
                y += s * (v - h)
        elif v < 0.0:
            for h, s in zip(self._hn, self._sn, strict=True):
                if v >= h:
                    break
                y += s * (v - h)
        return y

    def evaluate(self, v: ArrayLike) -> np.ndarray:
        """Vectorised S(v), same summation order as :meth:`__call__`."""
        vs = np.asarray(v, dtype=float)
        y = self._s0 * vs
        for h, s in zip(self._hp, self._sp, strict=True):
            y = y + s * np.maximum(vs - h, 0.0)
        for h, s in zip(self._hn, self._sn, strict=True):
            y = y + s * np.minimum(vs - h, 0.0)
        return y

    def inverse(self) -> DeadZoneSuperposition:
        """Analytic inverse S^-1, again a dead-zone superposition."""
        h, s, k0 = self.thresholds, self.weights, self._k0
        h_inv = self.evaluate(h)
        h_inv[k0] = 0.0
        s_inv = np.empty_like(s)
        s_inv[k0] = 1.0 / s[k0]
        for side in (np.arange(k0 + 1, h.size), np.arange(k0 - 1, -1, -1)):
            cum = s[k0] + np.cumsum(s[side])
            prev = np.concatenate([[s[k0]], cum[:-1]])
            s_inv[side] = -s[side] / (cum * prev)
        return DeadZoneSuperposition(h_inv, s_inv)

    def to_params(self) -> dict[str, Any]:
        return {
            "thresholds": [float(v) for v in self.thresholds],
            "weights": [float(v) for v in self.weights],
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> DeadZoneSuperposition:
        for key in ("thresholds", "weights"):
            if key not in params:
                raise ValueError(f"dead_zone params: missing '{key}'")
        return cls(params["thresholds"], params["weights"])


class ModifiedPrandtlIshlinskii(StreamingBlock):
    """Modified PI model y = offset + S[P[x]] (Kuhnen 2003), e.g. V -> m.

    ``pi`` maps x to an intermediate v (unit of y), ``dead_zone`` is S (v -> y - offset).
    """

    type_name = "modified_pi"

    def __init__(
        self, pi: PrandtlIshlinskii, dead_zone: DeadZoneSuperposition, offset: float = 0.0
    ) -> None:
        if not isinstance(pi, PrandtlIshlinskii):
            raise ValueError("pi must be a PrandtlIshlinskii")
        if not isinstance(dead_zone, DeadZoneSuperposition):
            raise ValueError("dead_zone must be a DeadZoneSuperposition")
        if not np.isfinite(offset):
            raise ValueError(f"offset must be finite, got {offset!r}")
        self.pi = pi
        self.dead_zone = dead_zone
        self.offset = float(offset)

    def reset(self) -> None:
        self.pi.reset()

    def step(self, u: float) -> float:
        return self.offset + self.dead_zone(self.pi.step(u))

    def process(self, u: ArrayLike) -> np.ndarray:
        return self.offset + self.dead_zone.evaluate(self.pi.process(u))

    def inverse(self, current_state: bool = False) -> ModifiedPrandtlIshlinskiiInverse:
        """Exact analytic inverse x = P^-1[S^-1[y - offset]].

        Starts from the transform of the initial state (``current_state=True``: of the
        current state), see :meth:`PrandtlIshlinskii.inverse`.
        """
        return ModifiedPrandtlIshlinskiiInverse(
            self.dead_zone.inverse(), self.pi.inverse(current_state), self.offset
        )

    def to_params(self) -> dict[str, Any]:
        return {
            "type": self.type_name,
            "pi": self.pi.to_params(),
            "dead_zone": self.dead_zone.to_params(),
            "offset": self.offset,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> ModifiedPrandtlIshlinskii:
        _check_type(params, cls.type_name)
        for key in ("pi", "dead_zone"):
            if key not in params:
                raise ValueError(f"modified_pi params: missing '{key}'")
        return cls(
            PrandtlIshlinskii.from_params(params["pi"]),
            DeadZoneSuperposition.from_params(params["dead_zone"]),
            float(params.get("offset", 0.0)),
        )


class ModifiedPrandtlIshlinskiiInverse(StreamingBlock):
    """Inverse of the modified PI: y -> x = P^-1[S^-1[y - offset]] (e.g. m -> V).

    ``dead_zone_inverse`` is S^-1, ``pi_inverse`` is P^-1 (a PI model itself).
    """

    type_name = "modified_pi_inverse"

    def __init__(
        self,
        dead_zone_inverse: DeadZoneSuperposition,
        pi_inverse: PrandtlIshlinskii,
        offset: float = 0.0,
    ) -> None:
        self.dead_zone_inverse = dead_zone_inverse
        self.pi_inverse = pi_inverse
        self.offset = float(offset)

    def reset(self) -> None:
        self.pi_inverse.reset()

    def step(self, u: float) -> float:
        return self.pi_inverse.step(self.dead_zone_inverse(float(u) - self.offset))

    def process(self, u: ArrayLike) -> np.ndarray:
        v = self.dead_zone_inverse.evaluate(_as_1d(u, "u") - self.offset)
        return self.pi_inverse.process(v)

    def inverse(self, current_state: bool = False) -> ModifiedPrandtlIshlinskii:
        return ModifiedPrandtlIshlinskii(
            self.pi_inverse.inverse(current_state), self.dead_zone_inverse.inverse(), self.offset
        )

    def to_params(self) -> dict[str, Any]:
        return {
            "type": self.type_name,
            "pi_inverse": self.pi_inverse.to_params(),
            "dead_zone_inverse": self.dead_zone_inverse.to_params(),
            "offset": self.offset,
        }

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> ModifiedPrandtlIshlinskiiInverse:
        _check_type(params, cls.type_name)
        for key in ("pi_inverse", "dead_zone_inverse"):
            if key not in params:
                raise ValueError(f"modified_pi_inverse params: missing '{key}'")
        return cls(
            DeadZoneSuperposition.from_params(params["dead_zone_inverse"]),
            PrandtlIshlinskii.from_params(params["pi_inverse"]),
            float(params.get("offset", 0.0)),
        )


def identify_modified_pi(
    x: ArrayLike,
    y: ArrayLike,
    thresholds: ArrayLike,
    n_dead_zones: int = 3,
    dead_zone_thresholds: ArrayLike | None = None,
    min_slope: float | None = None,
    min_dead_zone_slope: float = 1e-2,
    initial_state: ArrayLike | float = 0.0,
) -> tuple[ModifiedPrandtlIshlinskii, float]:
    """Fit a modified PI model by one bounded linear least-squares problem (Kuhnen 2003).

    Kuhnen's equation-error trick: with S^-1[u] = u + sum_{j != 0} q_j d_{h'_j}(u) (linear
    weight fixed to 1 as the normalisation) and u = y - y_c, y_c the mid-range of y,

        P[x] + c = S^-1[y - y_c]

    is linear in the PI weights, the PI offset c and the q_j.  Both sets are reparametrised
    in cumulative slopes (PI: W_i >= min_slope; S^-1, outward from 0 on each side:
    >= ``min_dead_zone_slope``), so monotonicity is a simple bound for ``lsq_linear``.

    ``dead_zone_thresholds`` are the h'_j of S^-1 in units of y relative to y_c (0 added);
    default ``n_dead_zones`` per side, equally spaced inside the half range of y.
    Returns ``(model, fit_percent)``, fit on the simulated output.
    """
    xs, ys = _check_xy(x, y)
    r = _as_1d(thresholds, "thresholds")
    PrandtlIshlinskii(r, np.ones_like(r))  # validates thresholds
    if int(n_dead_zones) != n_dead_zones or n_dead_zones < 0:
        raise ValueError(f"n_dead_zones must be an integer >= 0, got {n_dead_zones!r}")
    if min_dead_zone_slope <= 0:
        raise ValueError(f"min_dead_zone_slope must be > 0, got {min_dead_zone_slope!r}")
    y_c = 0.5 * (float(np.max(ys)) + float(np.min(ys)))
    u = ys - y_c
    half = 0.5 * float(np.ptp(ys))
    if half == 0:
        raise ValueError("y is constant: nothing to identify")
    if dead_zone_thresholds is None:
        k = np.arange(1, int(n_dead_zones) + 1) * (half / (n_dead_zones + 1))
        h_pos, h_neg = k, -k
    else:
        h_all = _as_1d(dead_zone_thresholds, "dead_zone_thresholds")
        h_pos = np.sort(h_all[h_all > 0])
        h_neg = np.sort(h_all[h_all < 0])[::-1]
    if min_slope is None:
        span = float(np.ptp(xs))
        if span == 0:
            raise ValueError("x is constant: nothing to identify")
        min_slope = 1e-3 * 2 * half / span
    z0 = np.broadcast_to(np.asarray(initial_state, dtype=float), r.shape).astype(float)
    z = play_operator_matrix(xs, r, z0)
    z[0] = xs
    cols = [z - np.vstack([z[1:], np.zeros((1, xs.size))])]  # PI, cumulative W
    lower = [np.full(r.size, float(min_slope))]
    cols.append(np.ones((1, xs.size)))  # PI offset c
    lower.append(np.array([-np.inf]))
    rhs = u.copy()
    for side in (h_pos, h_neg):
        if side.size == 0:
            continue
        d = np.array([np.maximum(u - h, 0.0) if h > 0 else np.minimum(u - h, 0.0) for h in side])
        # sum_k q_k d_k with q_k = Q_k - Q_{k-1}, Q_0 = 1:
        #   = sum_k Q_k (d_k - d_{k+1}) - d_1     (d_{m+1} = 0)
        diff = d - np.vstack([d[1:], np.zeros((1, xs.size))])
        cols.append(-diff)
        lower.append(np.full(side.size, float(min_dead_zone_slope)))
        rhs = rhs - d[0]
    a_mat = np.vstack(cols)
    lo = np.concatenate(lower)
    scale = np.linalg.norm(a_mat, axis=1)
    scale[scale == 0] = 1.0
    from scipy.optimize import lsq_linear  # here, not at the top: see core/__init__.py

    sol = lsq_linear((a_mat / scale[:, None]).T, rhs, bounds=(lo * scale, np.inf))
    p = sol.x / scale
    n_r = r.size
    big_w = p[:n_r]
    c = float(p[n_r])
    q_pos = p[n_r + 1 : n_r + 1 + h_pos.size]
    q_neg = p[n_r + 1 + h_pos.size :]
    pi = PrandtlIshlinskii(r, np.diff(big_w, prepend=0.0), offset=c, initial_state=z0)
    h_inv = np.concatenate([h_neg[::-1], [0.0], h_pos])
    s_inv = np.concatenate([np.diff(q_neg, prepend=1.0)[::-1], [1.0], np.diff(q_pos, prepend=1.0)])
    dead_zone = DeadZoneSuperposition(h_inv, s_inv).inverse()
    model = ModifiedPrandtlIshlinskii(pi, dead_zone, offset=y_c)
    y_hat = model.process(xs)
    model.reset()
    return model, fit_percent(ys, y_hat)


def branch_errors(x: ArrayLike, err: ArrayLike) -> dict[str, float]:
    """Error range on rising and on falling motion of the input (docs/models.md s.6).

    Sample k is rising if x[k] > x[k-1], falling if x[k] < x[k-1]; a sample with no change
    keeps the direction of the previous one (the first takes that of the first move).
    Returns ``rising_min``, ``rising_max``, ``falling_min``, ``falling_max`` (unit of
    ``err``; nan when a branch is empty) and ``rising_count``/``falling_count``.
    """
    xs = _as_1d(x, "x")
    es = _as_1d(err, "err")
    if xs.shape != es.shape:
        raise ValueError(f"err must have the length of x ({xs.size}), got {es.size}")
    direction = np.sign(np.diff(xs, prepend=xs[:1]))
    moving = np.nonzero(direction)[0]
    if moving.size:
        # forward-fill zeros with the last non-zero direction, back-fill the start
        idx = np.maximum.accumulate(np.where(direction != 0, np.arange(xs.size), -1))
        idx[idx < 0] = moving[0]
        direction = direction[idx]
    out: dict[str, float] = {}
    for name, mask in (("rising", direction > 0), ("falling", direction < 0)):
        sel = es[mask]
        out[f"{name}_min"] = float(sel.min()) if sel.size else float("nan")
        out[f"{name}_max"] = float(sel.max()) if sel.size else float("nan")
        out[f"{name}_count"] = int(sel.size)
    return out
