"""An upper bound on the force after a move, from what the controller knows.

The force model (docs/task.md) is ``F = k d (1 + sin theta)`` in front of the element
(``theta <= 90 deg``) and ``F = a + 2 k d`` behind it. The shield knows neither ``k`` nor
the direction ``p``; it knows the sensed force ``F`` at its position ``e`` (``d = |e|``),
its next position ``e'`` (``r = |e'|``, at angle ``alpha`` from ``e`` seen from G), and
an upper bound ``k_hat >= k``: every reading has ``F / d >= k`` (``1 + sin theta >= 1``
in front, ``a / d + 2 k >= k`` behind), so the smallest ``F / d`` seen so far is one.

Then (derivation in docs/deployment.md, "The shield's guarantee")::

    F(e') <= (r / d) F + k_hat r min(alpha, 1) + a_term,
    a_term = a                      if alpha > 0 (the move may cross theta = 90 deg)
             a max(0, 1 - r / d)    if alpha = 0 (radial move; a stays behind the element)

The first term is exact along the ray (``F`` is proportional to ``d`` at a fixed
direction in front), the second bounds the change of ``sin theta`` by the angle turned,
the third the constraint constant ``a`` the force jumps by when the move crosses
``theta = 90 deg``. The bound is tight along the ray and loose across it; it holds for
every ``k``, ``p`` and ``a <= a_term``'s ``a`` (the shield's ``constraint_force``).
"""

from __future__ import annotations

import numpy as np


def force_bound(e: np.ndarray, force: np.ndarray, e_next: np.ndarray, k_hat: np.ndarray,
                constraint_force: float) -> np.ndarray:
    """Upper bound on ``F(e_next)`` (N) for a batch: ``e``, ``e_next`` ``(n, 3)`` m,
    ``force`` the sensed ``F(e)`` and ``k_hat >= k`` ``(n,)``. Needs ``|e| > 0``."""
    d = np.linalg.norm(e, axis=-1)
    r = np.linalg.norm(e_next, axis=-1)
    cos_a = np.einsum("ij,ij->i", e, e_next) / np.maximum(d * r, 1e-300)
    sin_a = np.linalg.norm(np.cross(e, e_next), axis=-1) / np.maximum(d * r, 1e-300)
    alpha = np.where(r > 0.0, np.arctan2(sin_a, cos_a), 0.0)
    ratio = r / d
    radial = alpha <= 1e-12
    a_term = np.where(radial, constraint_force * np.maximum(0.0, 1.0 - ratio), constraint_force)
    return ratio * force + k_hat * r * np.minimum(alpha, 1.0) + a_term
