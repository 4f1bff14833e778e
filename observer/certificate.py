"""One check of an LMI certificate at a given point, shared by every use.

Every block is assembled at the point and its largest eigenvalue compared with the margin
asked of the solver; the Lyapunov matrices' smallest eigenvalues are compared with their
normalisation (``>= I``).  A point that fails is no certificate, whatever a solver's
status said (docs/method.md section 6, "Numerics").
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, assemble, index_grid

__all__ = ["PointCheck", "check_point"]

#: A block passes when its largest eigenvalue is <= -ACCEPT * margin: the solver was asked
#: for <= -margin, the other half absorbs its tolerance.
ACCEPT = 0.5
#: The Lyapunov matrices were asked >= I; below this smallest eigenvalue the point is
#: not a certificate.
LYAPUNOV_FLOOR = 0.5


@dataclass(frozen=True)
class PointCheck:
    """Eigenvalues of the assembled certificate at one point.

    Attributes
    ----------
    max_block_eigenvalue : float
        Largest eigenvalue over all blocks.
    worst_block : tuple of int
        Rule indices ``(i, j, h)``, 0-based, of the block that has it.
    min_lyapunov_eigenvalue : float
        Smallest eigenvalue over the Lyapunov matrices.
    margin : float
        The margin the blocks were asked to satisfy (``block <= -margin I``).
    """

    max_block_eigenvalue: float
    worst_block: tuple[int, int, int]
    min_lyapunov_eigenvalue: float
    margin: float

    @property
    def blocks_hold(self) -> bool:
        """Every block satisfies the margin (up to the accepted half)."""
        return self.max_block_eigenvalue <= -ACCEPT * self.margin

    @property
    def holds(self) -> bool:
        """The blocks hold and the Lyapunov matrices are positive definite as asked."""
        return self.blocks_hold and self.min_lyapunov_eigenvalue >= LYAPUNOV_FLOOR

    def problems(self, status: str) -> list[str]:
        """Sentences saying why the point is not a certificate (empty when it is)."""
        out = []
        if not self.blocks_hold:
            out.append(
                f"the solver returned status {status!r}, but at its point the largest block "
                f"eigenvalue is {self.max_block_eigenvalue:.3g} (block i, j, h = "
                f"{tuple(int(a) + 1 for a in self.worst_block)}), which violates the "
                f"requested margin -{self.margin:g}: the certificate does not hold"
            )
        if self.min_lyapunov_eigenvalue < LYAPUNOV_FLOOR:
            out.append(
                f"the Lyapunov matrix's smallest eigenvalue is "
                f"{self.min_lyapunov_eigenvalue:.3g}, far below the normalisation >= 1 "
                "that was asked: the point is not a certificate"
            )
        return out


def check_point(family: LmiFamily, aug: AugmentedModel, beta: float,
                values: Mapping[str, np.ndarray], margin: float, *, relaxation: str = "none",
                data: Mapping | None = None, index: BlockIndex | None = None) -> PointCheck:
    """Assemble every block of ``family`` at ``values`` and measure it against ``margin``."""
    data = {} if data is None else data
    if index is None:
        index = index_grid(aug.q, relaxation, family.outer(aug, data))
    blocks = assemble(family, aug, beta, values, relaxation, data, index)
    eig_max = np.linalg.eigvalsh(blocks)[:, -1]
    worst = int(np.argmax(eig_max))
    lyap = min(np.linalg.eigvalsh(values[name])[0] for name in family.lyapunov)
    return PointCheck(float(eig_max[worst]), tuple(int(a[worst]) for a in index),
                      float(lyap), float(margin))
