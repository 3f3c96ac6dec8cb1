"""Modes of a linear mechanical system M e'' + D e' + K e = u."""

from typing import NamedTuple

import numpy as np
import scipy.linalg

__all__ = ["ModalResult", "mechanical_state_space", "modal_analysis"]


class ModalResult(NamedTuple):
    """Undamped modes of (M, K) with the modal damping ratios of D, sorted by frequency."""

    omega: np.ndarray
    """Natural frequencies omega_i [rad/s], ascending."""
    zeta: np.ndarray
    """Modal damping ratios zeta_i."""
    shapes: np.ndarray
    """Mode shapes phi_i as columns, normalised to phi_i^T M phi_i = 1."""


def modal_analysis(M, K, D):
    """Natural frequencies, modal damping ratios and mode shapes.

    Solves the generalised eigenproblem

        K phi_i = omega_i^2 M phi_i

    and projects the damping onto each mode,

        zeta_i = phi_i^T D phi_i / (2 omega_i phi_i^T M phi_i).

    The zeta_i are the exact damping ratios of the damped system when D is diagonal in the
    modal basis (classical damping, e.g. ``design_damping``); otherwise they are the usual
    modal approximation.

    Parameters
    ----------
    M : array_like
        Symmetric positive definite (n, n) inertia matrix.
    K : array_like
        Symmetric positive definite (n, n) stiffness matrix.
    D : array_like
        (n, n) damping matrix.

    Returns
    -------
    ModalResult
        ``omega`` (n,), ``zeta`` (n,) and ``shapes`` (n, n), sorted by omega.
    """
    M = np.asarray(M, dtype=float)
    K = np.asarray(K, dtype=float)
    D = np.asarray(D, dtype=float)
    omega_sq, phi = scipy.linalg.eigh(K, M)
    if omega_sq.min() <= 1e-12 * np.abs(omega_sq).max():
        raise ValueError("stiffness matrix must be positive definite to define natural modes")
    omega = np.sqrt(omega_sq)
    modal_mass = np.einsum("ji,jk,ki->i", phi, M, phi)
    modal_damping = np.einsum("ji,jk,ki->i", phi, D, phi)
    zeta = modal_damping / (2.0 * omega * modal_mass)
    order = np.argsort(omega)
    return ModalResult(omega[order], zeta[order], phi[:, order])


def mechanical_state_space(M, K, D, names=None):
    """State-space model of M e'' + D e' + K e = tau with the positions as outputs.

        x = [e; e'],   x' = [[0, I], [-M^-1 K, -M^-1 D]] x + [[0], [M^-1]] tau,   y = e.

    ``control.damp`` of this system returns the pole magnitudes and damping ratios. For a
    classically damped system each mode with zeta_i < 1 is a complex pair with
    |s| = omega_i and damping ratio zeta_i; a mode with zeta_i >= 1 gives two real poles
    s = -omega_i (zeta_i -+ sqrt(zeta_i^2 - 1)), for which ``control.damp`` reports a damping
    ratio of 1.0 each (their product is omega_i^2 and their sum -2 zeta_i omega_i), so the
    modal ratio has to be read from ``modal_analysis``.

    Parameters
    ----------
    M, K, D : array_like
        (n, n) inertia, stiffness and damping matrices.
    names : sequence of str, optional
        Labels of the n coordinates; default "1", ..., "n". The signals are named
        "q[label]", "qdot[label]" (states), "tau[label]" (inputs) and "q[label]" (outputs).

    Returns
    -------
    control.StateSpace
        Continuous-time system with 2n states, n inputs and n outputs.
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    labels = [str(i + 1) for i in range(n)] if names is None else [str(s) for s in names]
    if len(labels) != n:
        raise ValueError(f"expected {n} coordinate names, got {len(labels)}")
    M_inv_K = np.linalg.solve(M, np.asarray(K, dtype=float))
    M_inv_D = np.linalg.solve(M, np.asarray(D, dtype=float))
    zero, eye = np.zeros((n, n)), np.eye(n)
    A = np.block([[zero, eye], [-M_inv_K, -M_inv_D]])
    B = np.vstack([zero, np.linalg.inv(M)])
    C = np.hstack([eye, zero])
    positions = [f"q[{s}]" for s in labels]
    import control  # imported here: python-control is slow to import

    return control.ss(
        A,
        B,
        C,
        np.zeros((n, n)),
        states=positions + [f"qdot[{s}]" for s in labels],
        inputs=[f"tau[{s}]" for s in labels],
        outputs=positions,
    )
