"""Control allocation: the matrix L of (12) and its usable generalized inverse (19)."""

from typing import Tuple

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.params import PlantParams

#: How the generalized inverse of (19) is computed: ``right_inverse`` = L^T (L L^T)^-1 (the
#: default), ``pinv`` = numpy.linalg.pinv (SVD).  The two agree to rounding (about 1e-16);
#: the report runs the other one to find verdicts that rest on exact cancellations.
INVERSES: Tuple[str, ...] = ('right_inverse', 'pinv')


def allocation_matrix(params: PlantParams) -> npt.NDArray[np.float64]:
    """Build the matrix L of (12), mapping rotor forces to virtual inputs.

    Parameters
    ----------
    params : PlantParams

    Returns
    -------
    ndarray, shape (3, 4)
        ``[U_phi, U_theta, U_psi] = L @ [F_r, F_f, F_l, F_b]``; U_phi, U_theta in N,
        U_psi in N scaled by C_D/K_p.

    """
    r = params.yaw_ratio
    return np.array([
        [1.0, 0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0, -1.0],
        [r, -r, r, -r],
    ])


def right_inverse(L: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Compute the generalized inverse used in (19), shape (4, 3).

    (19) prints ``(L^T L)^-1 L^T``, which does not exist: L is 3x4, so ``L^T L`` is 4x4
    of rank 3.  The usable inverse is the Moore-Penrose right inverse
    ``L^T (L L^T)^-1``, which satisfies ``L @ L^- = I_3`` and gives the forces of least
    norm.
    """
    L = np.asarray(L, dtype=float)
    return L.T @ np.linalg.inv(L @ L.T)


def generalized_inverse(L: npt.ArrayLike, method: str = 'right_inverse'
                        ) -> npt.NDArray[np.float64]:
    """Return the inverse of (19) computed by ``method`` (:data:`INVERSES`), shape (4, 3)."""
    if method == 'right_inverse':
        return right_inverse(L)
    if method == 'pinv':
        return np.linalg.pinv(np.asarray(L, dtype=float))
    raise ValueError(f'unknown inverse {method!r}; choose from {", ".join(INVERSES)}')


class Allocator:
    """Maps virtual inputs nu = [U_phi, U_theta, U_psi] to rotor forces, (19).

    Parameters
    ----------
    params : PlantParams
    inverse : str
        How L^- is computed (:data:`INVERSES`); the right inverse by default.

    """

    def __init__(self, params: PlantParams, inverse: str = 'right_inverse') -> None:
        self.L: npt.NDArray[np.float64] = allocation_matrix(params)
        self.inverse = inverse
        self.L_inv: npt.NDArray[np.float64] = generalized_inverse(self.L, inverse)

    def forces(self, nu: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Map to rotor forces u = L^- nu, (19); nu shape (..., 3) -> (..., 4), N."""
        return np.asarray(nu) @ self.L_inv.T
