"""Control allocation: the matrix L of (12) and its usable generalized inverse (19)."""

import numpy as np
import numpy.typing as npt

from hover_afsmc.core.params import PlantParams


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


class Allocator:
    """Maps virtual inputs nu = [U_phi, U_theta, U_psi] to rotor forces, (19)."""

    def __init__(self, params: PlantParams) -> None:
        self.L: npt.NDArray[np.float64] = allocation_matrix(params)
        self.L_inv: npt.NDArray[np.float64] = right_inverse(self.L)

    def forces(self, nu: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Map to rotor forces u = L^- nu, (19); nu shape (..., 3) -> (..., 4), N."""
        return np.asarray(nu) @ self.L_inv.T
