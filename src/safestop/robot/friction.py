"""Joint friction of eq. (7): viscous F_v qd plus Coulomb f_c sign(qd), or Gaz's sigmoid."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safestop.validation import as_finite_array


@dataclass(frozen=True)
class FrictionModel:
    """Friction torque that the motors must supply, tau_f(qd), added to the rigid-body torque.

    Parameters
    ----------
    viscous
        F_v, viscous coefficients [N m s/rad], shape (n,).
    coulomb
        f_c, Coulomb coefficients [N m], shape (n,).
    kind
        ``"linear"``: tau_f = F_v qd + f_c sign(qd), as eq. (7) of the paper.
        ``"sigmoid"``: Gaz et al.'s identified model
        phi1 / (1 + exp(-phi2 (qd + phi3))) - phi1 / (1 + exp(-phi2 phi3)).
    phi1, phi2, phi3
        Sigmoid parameters (only for ``kind="sigmoid"``).
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    kind: str = "linear"
    phi1: np.ndarray | None = None
    phi2: np.ndarray | None = None
    phi3: np.ndarray | None = None

    def __post_init__(self) -> None:
        v = as_finite_array("FrictionModel.viscous", self.viscous, shape=(None,))
        n = v.shape[0]
        object.__setattr__(self, "viscous", v)
        object.__setattr__(self, "coulomb", as_finite_array("FrictionModel.coulomb", self.coulomb, (n,)))
        if self.kind not in ("linear", "sigmoid", "none"):
            raise ValueError(f"FrictionModel.kind must be 'linear', 'sigmoid' or 'none', got {self.kind!r}")
        if self.kind == "sigmoid":
            for p in ("phi1", "phi2", "phi3"):
                val = getattr(self, p)
                if val is None:
                    raise ValueError(f"FrictionModel.{p} is required for kind='sigmoid'")
                object.__setattr__(self, p, as_finite_array(f"FrictionModel.{p}", val, (n,)))

    @property
    def n(self) -> int:
        return int(self.viscous.shape[0])

    def torque(self, qd: np.ndarray, sign: np.ndarray | None = None) -> np.ndarray:
        """Friction torque at joint speed ``qd`` (shape (..., n)).

        Parameters
        ----------
        qd
            Joint velocities.
        sign
            Optional override of sign(qd) for the Coulomb term. At the last instant of a stop
            the speed is exactly zero and sign(0) = 0 would drop the term; the stop supplies
            the sign of the motion just before rest instead (see docs/method.md).
        """
        if self.kind == "none":
            return np.zeros_like(qd)
        if self.kind == "sigmoid":
            phi1, phi2, phi3 = self.phi1, self.phi2, self.phi3
            return phi1 / (1.0 + np.exp(-phi2 * (qd + phi3))) - phi1 / (1.0 + np.exp(-phi2 * phi3))
        s = np.sign(qd) if sign is None else sign
        return self.viscous * qd + self.coulomb * s

    def scaled(self, factor: float) -> FrictionModel:
        """The same model with every coefficient multiplied by ``factor`` (plant mismatch)."""
        kw = {}
        if self.kind == "sigmoid":
            kw = {"phi1": self.phi1 * factor, "phi2": self.phi2, "phi3": self.phi3}
        return FrictionModel(self.viscous * factor, self.coulomb * factor, self.kind, **kw)
