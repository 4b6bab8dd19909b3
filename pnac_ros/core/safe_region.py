"""The safe region Theta = {theta : A theta <= b} over named gains (paper section 9)."""

from collections.abc import Iterable, Mapping, Sequence
from typing import Any, Literal, overload

import numpy as np

from pnac_ros.core.array_types import ArrayLike, FloatArray
from pnac_ros.core.interior import chebyshev_centre, InfeasibleRegionError, unbounded_direction
from pnac_ros.core.projection import ProjectionCertificate, Projector

__all__ = ['SafeRegion', 'SafeRegionBuilder', 'SafeRegionError']


class SafeRegionError(ValueError):
    """A safe region that cannot be used: malformed, empty, flat or unbounded."""


class SafeRegion:
    """
    The polytope A theta <= b over gains named gain_names, validated on construction.

    Every row must be finite and non-zero, the region must have an interior (a strictly
    interior Chebyshev centre exists) and be bounded. `contains` is exact: no tolerance.
    Shapes: A (m, n) with n = len(gain_names), b (m,), theta (n,).
    """

    def __init__(self, A: ArrayLike, b: ArrayLike, gain_names: Iterable[object],
                 row_labels: Iterable[str] | None = None, *,
                 source: str = 'safe region') -> None:
        self.source = source
        names = [str(g) for g in gain_names]
        if len(set(names)) != len(names):
            raise SafeRegionError(f'{source}: gain names repeat: {names}')
        A = np.array(A, dtype=float, ndmin=2)
        b = np.array(b, dtype=float, ndmin=1)
        if A.size == 0:
            raise SafeRegionError(f'{source}: no constraint rows')
        if A.ndim != 2 or A.shape[1] != len(names):
            raise SafeRegionError(f'{source}: A has shape {A.shape}, expected (rows, '
                                  f'{len(names)}) for gains {names}')
        if b.shape != (A.shape[0],):
            raise SafeRegionError(f'{source}: b has {b.size} entries for {A.shape[0]} rows')
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise SafeRegionError(f'{source}: A or b contains NaN or Inf')
        zero = np.flatnonzero(~np.any(A != 0.0, axis=1))
        if zero.size:
            raise SafeRegionError(f'{source}: row {int(zero[0])} of A is all zeros')
        self.A, self.b, self.gain_names = A, b, names
        self.row_labels = list(row_labels) if row_labels is not None else [
            self._describe(i) for i in range(len(b))]
        if len(self.row_labels) != len(b):
            raise SafeRegionError(f'{source}: {len(self.row_labels)} row labels for '
                                  f'{len(b)} rows')
        try:
            self._centre = chebyshev_centre(A, b)
        except InfeasibleRegionError as exc:
            raise SafeRegionError(f'{source}: {exc}') from None
        d = unbounded_direction(A)
        if d is not None:
            pretty = ', '.join(f'{g}={v:+.3g}' for g, v in zip(names, d))
            raise SafeRegionError(f'{source}: the region is unbounded along ({pretty})')
        self._projector = Projector(A, b, self._centre)

    @property
    def n(self) -> int:
        """Return the number of gains (the dimension of theta)."""
        return len(self.gain_names)

    def _describe(self, i: int) -> str:
        terms = ' '.join(f'{a:+g}*{g}' for a, g in zip(self.A[i], self.gain_names) if a != 0)
        return f'{terms} <= {self.b[i]:g}'

    def _theta(self, theta: ArrayLike) -> FloatArray:
        theta = np.asarray(theta, dtype=float).reshape(-1)
        if theta.size != self.n:
            raise SafeRegionError(f'{self.source}: {theta.size} gains given, expected '
                                  f'{self.n} ({", ".join(self.gain_names)})')
        return theta

    def contains(self, theta: ArrayLike) -> bool:
        """Return True iff A theta <= b holds exactly in every row (NaN/Inf never do)."""
        theta = self._theta(theta)
        return bool(np.all(np.isfinite(theta)) and np.all(self.A @ theta <= self.b))

    def margins(self, theta: ArrayLike) -> FloatArray:
        """Return the slack b - A theta of every row (negative where violated); (m,)."""
        return self.b - self.A @ self._theta(theta)

    def violated_rows(self, theta: ArrayLike) -> list[int]:
        """Return the indices of the rows that theta violates."""
        return [int(i) for i in np.flatnonzero(self.margins(theta) < 0)]

    def interior_point(self) -> FloatArray:
        """Return the Chebyshev centre: strictly inside every row."""
        return self._centre.copy()

    @overload
    def project(self, y: ArrayLike, G: ArrayLike,
                certificate: Literal[False] = False) -> FloatArray: ...

    @overload
    def project(self, y: ArrayLike, G: ArrayLike,
                certificate: Literal[True]) -> tuple[FloatArray, ProjectionCertificate]: ...

    @overload
    def project(self, y: ArrayLike, G: ArrayLike, certificate: bool
                ) -> FloatArray | tuple[FloatArray, ProjectionCertificate]: ...

    def project(self, y: ArrayLike, G: ArrayLike, certificate: bool = False
                ) -> FloatArray | tuple[FloatArray, ProjectionCertificate]:
        """Pi_Theta^G(y) (paper eq. 5), exact feasibility guaranteed; see Projector."""
        return self._projector(y, G, certificate=certificate)

    def matrix(self) -> FloatArray:
        """Return the rows x (n + 1) matrix [A | b]."""
        return np.hstack([self.A, self.b[:, None]])

    def __repr__(self) -> str:
        return f'SafeRegion({self.n} gains, {len(self.b)} rows, from {self.source})'

    @classmethod
    def box(cls, gain_names: Sequence[str], lower: ArrayLike, upper: ArrayLike,
            **kwargs: Any) -> 'SafeRegion':
        """Build the box lower <= theta <= upper (lower, upper: scalars or (n,))."""
        builder = SafeRegionBuilder(gain_names)
        for g, lo, hi in zip(builder.gain_names, np.broadcast_to(lower, (len(gain_names),)),
                             np.broadcast_to(upper, (len(gain_names),))):
            builder.bounds(g, lo, hi)
        return builder.build(**kwargs)


class SafeRegionBuilder:
    """Collects rows of A theta <= b by gain name: box limits, l1 pair limits, linear rows."""

    _rows: list[FloatArray]
    _b: list[float]
    _labels: list[str]

    def __init__(self, gain_names: Iterable[object]) -> None:
        self.gain_names = [str(g) for g in gain_names]
        self._index = {g: i for i, g in enumerate(self.gain_names)}
        self._rows, self._b, self._labels = [], [], []

    def _col(self, name: str) -> int:
        if name not in self._index:
            raise SafeRegionError(f'unknown gain {name!r}; gains are {self.gain_names}')
        return self._index[name]

    def row(self, coefficients: Mapping[str, float], rhs: float,
            label: str | None = None) -> 'SafeRegionBuilder':
        """Add sum_g coefficients[g] * theta_g <= rhs (coefficients a dict by gain name)."""
        a = np.zeros(len(self.gain_names))
        for name, value in coefficients.items():
            a[self._col(name)] += float(value)
        self._rows.append(a)
        self._b.append(float(rhs))
        self._labels.append(label or ' '.join(f'{v:+g}*{g}' for g, v in
                                              coefficients.items()) + f' <= {float(rhs):g}')
        return self

    def bounds(self, name: str, lower: float | None = None,
               upper: float | None = None) -> 'SafeRegionBuilder':
        """Add lower <= theta_name <= upper (either side may be None)."""
        if lower is not None and upper is not None and not float(lower) < float(upper):
            raise SafeRegionError(f'gain {name!r}: lower bound {lower} is not below '
                                  f'upper bound {upper}')
        if upper is not None:
            self.row({name: 1.0}, upper, f'{name} <= {float(upper):g}')
        if lower is not None:
            self.row({name: -1.0}, -float(lower), f'{name} >= {float(lower):g}')
        return self

    def l1_pair(self, gi: str, gj: str, c: float) -> 'SafeRegionBuilder':
        """Add |theta_gi| + |theta_gj| <= c as the four rows +-theta_gi +-theta_gj <= c."""
        if gi == gj:
            raise SafeRegionError(f'l1 pair needs two different gains, got {gi!r} twice')
        if not float(c) > 0:
            raise SafeRegionError(f'l1 limit |{gi}| + |{gj}| <= {c} must be positive')
        for si in (1.0, -1.0):
            for sj in (1.0, -1.0):
                self.row({gi: si, gj: sj}, c, f'|{gi}| + |{gj}| <= {float(c):g} '
                         f'({"+" if si > 0 else "-"}{gi} {"+" if sj > 0 else "-"}{gj})')
        return self

    def build(self, **kwargs: Any) -> SafeRegion:
        """Return the validated SafeRegion of the rows collected so far."""
        if not self._rows:
            raise SafeRegionError(f'{kwargs.get("source", "safe region")}: no constraint rows')
        return SafeRegion(np.array(self._rows), np.array(self._b), self.gain_names,
                          self._labels, **kwargs)
