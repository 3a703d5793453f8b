"""Rate-dependent PI model: static PI in series with a linear discrete model (bimorph paper).

docs/models.md s.2 "Rate dependence" (bimorph paper section 2.3, Table 2)::

    y = G[ P[x] ],     G(z) = B(z^-1) / A(z^-1) at sample period Ts

P is the static PI (x in V -> v in m, its quasi-static displacement; or Kuhnen's modified
PI c + S[P[x]], docs/models.md s.2 "Rate-dependent modified PI"), G a linear model with
static gain about 1 m/m identified by ARX (least squares) from v to the measured
displacement.  If the record was taken through the PI inverse (x = P^-1[y_d]), then
v = y_d, which is the paper's "ARX from the PI-inverse drive to the displacement".

Compensation: x = P^-1[ G^+[y_d] ] with G^+ a stable, causal approximate inverse of G
(:func:`stable_inverse`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from piezo_openloop.core.block import StreamingBlock
from piezo_openloop.core.hysteresis.asymmetric import ModifiedPrandtlIshlinskii
from piezo_openloop.core.hysteresis.identification import _check_xy, fit_percent
from piezo_openloop.core.hysteresis.prandtl_ishlinskii import PrandtlIshlinskii, _check_type
from piezo_openloop.core.linear import DiscreteTransferFunction

ArrayLike = Sequence[float] | np.ndarray


def identify_arx(
    u: ArrayLike, y: ArrayLike, na: int, nb: int, nk: int, sample_period: float
) -> tuple[DiscreteTransferFunction, float]:
    """ARX model by linear least squares (bimorph paper: MATLAB ``arx``).

        y(k) + a_1 y(k-1) + ... + a_na y(k-na) = b_0 u(k-nk) + ... + b_{nb-1} u(k-nk-nb+1)

    ``u``, ``y`` same length (units of input and output), ``sample_period`` Ts in s.
    Returns ``(G, fit_percent)`` with G = (b, a) in lfilter convention (b has nk leading
    zeros); the fit is on the simulated output, started at rest or at the steady state
    for u[0], whichever fits better.
    """
    us, ys = _check_xy(u, y)
    for name, val, low in (("na", na, 0), ("nb", nb, 1), ("nk", nk, 0)):
        if int(val) != val or val < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {val!r}")
    na, nb, nk = int(na), int(nb), int(nk)
    start = max(na, nk + nb - 1)
    rows = us.size - start
    if rows < na + nb + 1:
        raise ValueError(f"u, y: {us.size} samples are too few for na={na}, nb={nb}, nk={nk}")
    k = np.arange(start, us.size)
    cols = [-ys[k - i] for i in range(1, na + 1)] + [us[k - nk - j] for j in range(nb)]
    phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(phi, ys[k], rcond=None)
    a = np.concatenate([[1.0], theta[:na]])
    b = np.concatenate([np.zeros(nk), theta[na:]])
    g = DiscreteTransferFunction(b, a, sample_period)
    n = max(b.size, a.size)
    bp, ap = np.pad(b, (0, n - b.size)), np.pad(a, (0, n - a.size))
    from scipy.signal import lfilter, lfilter_zi  # here, not at the top: see core/__init__.py

    try:
        zi = lfilter_zi(bp, ap) * us[0] if n > 1 else None
    except (ValueError, np.linalg.LinAlgError):
        zi = None
    fit = fit_percent(ys, lfilter(bp, ap, us))  # from rest
    if zi is not None and np.all(np.isfinite(zi)):  # or from the steady state for u[0]
        fit = max(fit, fit_percent(ys, lfilter(bp, ap, us, zi=zi)[0]))
    return g, fit


def stable_inverse(
    g: DiscreteTransferFunction, max_zero_radius: float = 0.9
) -> tuple[DiscreteTransferFunction, int]:
    """Stable, causal approximate inverse G^+ of G = z^-nk B'(z^-1) / A(z^-1).

    - the pure delay z^-nk (leading zeros of b) cannot be inverted causally: the improper
      advance z^nk is made proper by nk poles at z = 0 (the fastest discrete poles), so
      G G^+ = z^-nk: the compensated path lags the reference by ``delay`` = nk samples;
    - zeros of B' with |q| > ``max_zero_radius`` (non-minimum-phase ones, and lightly
      damped ones such as the sampling zero near z = -1 that would make G^+ ring) are
      *replaced* by their static gain: the factor (1 - q z^-1) becomes (1 - q), which keeps
      the DC gain of G G^+ exactly 1;
    - the poles of G become the zeros of G^+ (an unstable G is allowed).

    Returns ``(G_plus, delay)``.
    """
    if not 0 < max_zero_radius <= 1:
        raise ValueError(f"max_zero_radius must be in (0, 1], got {max_zero_radius!r}")
    b = np.trim_zeros(g.b, "b")
    nz = np.nonzero(b)[0]
    if nz.size == 0:
        raise ValueError("g: numerator B is zero, the model has no inverse")
    delay = int(nz[0])
    bp = b[delay:]
    roots = np.roots(bp) if bp.size > 1 else np.empty(0)
    keep = roots[np.abs(roots) <= max_zero_radius]
    drop = roots[np.abs(roots) > max_zero_radius]
    num_poly = bp[0] * np.poly(keep) if keep.size else np.array([bp[0]])
    gain = np.prod(1.0 - drop) if drop.size else 1.0
    num = np.real_if_close(num_poly * gain, tol=1e6)
    if np.iscomplexobj(num):
        num = np.real(num)
    a = np.trim_zeros(g.a, "b")
    return DiscreteTransferFunction(a, num, g.sample_period), delay


StaticPI = PrandtlIshlinskii | ModifiedPrandtlIshlinskii


def _rest_output(pi: StaticPI) -> float:
    """P at its initial state, without stepping it: offset + sum_i w_i z_i(-1) (unit of y);
    for a modified PI, offset + S[that]."""
    if isinstance(pi, ModifiedPrandtlIshlinskii):
        return float(pi.offset + pi.dead_zone(_rest_output(pi.pi)))
    return float(pi.offset + np.dot(pi.weights, pi.initial_state))


def _static_from_params(params: Mapping[str, Any]) -> StaticPI:
    """The static part P of ``pi`` params: a PI, or a modified PI (``type: modified_pi``)."""
    if isinstance(params, Mapping) and params.get("type") == ModifiedPrandtlIshlinskii.type_name:
        return ModifiedPrandtlIshlinskii.from_params(params)
    return PrandtlIshlinskii.from_params(params)


class RateDependentPI(StreamingBlock):
    """Rate-dependent PI model y = G[P[x]] (bimorph paper), e.g. V -> m; P a PI or a
    modified PI (:class:`~piezo_openloop.core.hysteresis.asymmetric.ModifiedPrandtlIshlinskii`).

    ``settled``: False (default) starts G from the zero state; True starts it in the
    equilibrium for P's output at its initial state (an actuator at rest, so that the
    model's first output is P's rest displacement, not a transient from 0 m).
    """

    type_name = "rate_dependent_pi"

    def __init__(
        self,
        pi: StaticPI,
        linear: DiscreteTransferFunction,
        max_zero_radius: float = 0.9,
        settled: bool = False,
    ) -> None:
        if not isinstance(pi, (PrandtlIshlinskii, ModifiedPrandtlIshlinskii)):
            raise ValueError("pi must be a PrandtlIshlinskii or a ModifiedPrandtlIshlinskii")
        if not isinstance(linear, DiscreteTransferFunction):
            raise ValueError("linear must be a DiscreteTransferFunction")
        if not 0 < max_zero_radius <= 1:
            raise ValueError(f"max_zero_radius must be in (0, 1], got {max_zero_radius!r}")
        self.pi = pi
        self.linear = linear
        self.max_zero_radius = float(max_zero_radius)
        self.settled = bool(settled)
        self.reset()

    def reset(self) -> None:
        self.pi.reset()
        self.linear.reset()
        if self.settled:
            self.linear.set_steady_state(_rest_output(self.pi))

    def step(self, u: float) -> float:
        return self.linear.step(self.pi.step(u))

    def process(self, u: ArrayLike) -> np.ndarray:
        return self.linear.process(self.pi.process(u))

    def inverse(self) -> RateDependentPIInverse:
        """Compensator x = P^-1[G^+[y_d]], G^+ from :func:`stable_inverse`."""
        return RateDependentPIInverse(self.pi, self.linear, self.max_zero_radius, self.settled)

    def to_params(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "type": self.type_name,
            "pi": self.pi.to_params(),
            "linear": self.linear.to_params(),
            "max_zero_radius": self.max_zero_radius,
        }
        if self.settled:
            out["settled"] = True
        return out

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> RateDependentPI:
        _check_type(params, cls.type_name)
        for key in ("pi", "linear"):
            if key not in params:
                raise ValueError(f"rate_dependent_pi params: missing '{key}'")
        return cls(
            _static_from_params(params["pi"]),
            DiscreteTransferFunction.from_params(params["linear"]),
            float(params.get("max_zero_radius", 0.9)),
            bool(params.get("settled", False)),
        )


class RateDependentPIInverse(StreamingBlock):
    """Rate-dependent compensator y_d (m) -> x (V): x = P^-1[ G^+[y_d] ].

    Built from the forward parts ``pi`` (P) and ``linear`` (G).  G^+ is the stable causal
    inverse of :func:`stable_inverse`: the delay of G is not inverted (``delay_samples``
    poles at z = 0), and zeros outside ``max_zero_radius`` are replaced by their static
    gain.  So the compensated plant tracks y_d delayed by ``delay_samples`` samples.
    ``settled``: G^+ starts in the equilibrium for the model's rest displacement.
    """

    type_name = "rate_dependent_pi_inverse"

    def __init__(
        self,
        pi: StaticPI,
        linear: DiscreteTransferFunction,
        max_zero_radius: float = 0.9,
        settled: bool = False,
    ) -> None:
        self.model = RateDependentPI(pi, linear, max_zero_radius, settled)
        self.linear_inverse, self.delay_samples = stable_inverse(linear, max_zero_radius)
        self.pi_inverse = pi.inverse()
        self.reset()

    def reset(self) -> None:
        self.linear_inverse.reset()
        self.pi_inverse.reset()
        if self.model.settled:
            self.linear_inverse.set_steady_state(_rest_output(self.model.pi))

    def step(self, u: float) -> float:
        return self.pi_inverse.step(self.linear_inverse.step(u))

    def process(self, u: ArrayLike) -> np.ndarray:
        return self.pi_inverse.process(self.linear_inverse.process(u))

    def inverse(self) -> RateDependentPI:
        return RateDependentPI.from_params(self.model.to_params())

    def to_params(self) -> dict[str, Any]:
        params = self.model.to_params()
        params["type"] = self.type_name
        return params

    @classmethod
    def from_params(cls, params: Mapping[str, Any]) -> RateDependentPIInverse:
        _check_type(params, cls.type_name)
        model = RateDependentPI.from_params({**params, "type": RateDependentPI.type_name})
        return cls(model.pi, model.linear, model.max_zero_radius, model.settled)


def identify_rate_dependent_pi(
    x: ArrayLike,
    y: ArrayLike,
    pi: PrandtlIshlinskii,
    sample_period: float,
    na: int = 2,
    nb: int = 2,
    nk: int = 1,
    max_zero_radius: float = 0.9,
) -> tuple[RateDependentPI, float]:
    """Identify G of y = G[P[x]] by ARX from v = P[x] (P run from its initial state) to y.

    ``x`` drive (V), ``y`` displacement (m), ``sample_period`` Ts (s); the static ``pi`` is
    identified beforehand at low rate (:func:`identify_pi`).  Returns ``(model, fit %)``
    with the fit of the whole rate-dependent model on the simulated output.
    """
    xs, ys = _check_xy(x, y)
    p = PrandtlIshlinskii.from_params(pi.to_params())
    v = p.process(xs)
    g, _ = identify_arx(v, ys, na, nb, nk, sample_period)
    model = RateDependentPI(PrandtlIshlinskii.from_params(pi.to_params()), g, max_zero_radius)
    y_hat = model.process(xs)
    model.reset()
    return model, fit_percent(ys, y_hat)
