"""The split conformal claim of a footprint: the threshold rank and the confidence it gives.

With n2 calibration rows, the region {score <= the k-th smallest calibration score} holds a
fraction of the distribution distributed as Beta(k, n2 + 1 - k) (or larger, with ties), so it
holds at least p with probability P(Binomial(n2, p) <= k - 1). `threshold_rank` is the smallest
k at which that is >= c (else n2), `rank_confidence` the probability of a given k, and
`calibration_members_needed` the fewest rows that can claim (p, c) at all (Wilks 1941).
docs/footprint.md gives the argument. No ROS imports. scipy.special is imported where it is
used, not with the module: it takes a quarter of a second, which the node's start need not pay.
"""

from __future__ import annotations

import math


def calibration_members_needed(containment: float, confidence: float) -> int:
    """Fewest calibration rows that can claim ``(containment, confidence)``, all kept.

    Keeping every one of n2 rows claims 1 - p**n2 (Wilks 1941), so n2 >= ln(1 - c) / ln(p).

    Parameters
    ----------
    containment : float
        p, in (0, 1).
    confidence : float
        c, in (0, 1).

    Returns
    -------
    int
        998 for (0.997, 0.95).

    Raises
    ------
    ValueError
        If p or c is not in (0, 1) (at p = 1 no finite number suffices).
    """
    if not (0.0 < containment < 1.0) or not (0.0 < confidence < 1.0):
        raise ValueError(
            f"containment and confidence must be in (0, 1), got {containment!r}, {confidence!r}"
        )
    needed = math.log1p(-confidence) / math.log(containment)
    # A quotient such as 997.0000000001 that means 997 should not become 998.
    return max(1, math.ceil(round(needed, 9)))


def members_needed(containment: float, confidence: float) -> int:
    """Fewest rows (landed) for which ``containment_polygon`` can claim (p, c): twice the
    calibration rows needed, as half of the rows train (`calibration_members_needed`)."""
    return 2 * calibration_members_needed(containment, confidence)


def threshold_rank(calibration_count: int, containment: float, confidence: float) -> int:
    """The conformal rank k: the smallest with P(Binomial(n2, p) <= k - 1) >= c, else n2.

    Parameters
    ----------
    calibration_count : int
        n2, >= 0.
    containment, confidence : float
        p in (0, 1], c in (0, 1).

    Returns
    -------
    int
        k in [1, n2] (0 when n2 = 0).
    """
    n2 = int(calibration_count)
    if n2 <= 0:
        return 0
    if containment >= 1.0:
        return n2
    # The smallest m = k - 1 with P(Binomial(n2, p) <= m) >= c is the binomial quantile. The
    # normal approximation only starts the search; the walk checks each step against the
    # distribution function itself (scipy.special.bdtr), so the result is exact.
    from scipy.special import ndtri  # imported here: module docstring

    spread = math.sqrt(n2 * containment * (1.0 - containment))
    m = min(max(int(n2 * containment + float(ndtri(confidence)) * spread), 0), n2)
    while m > 0 and _binomial_cdf(m - 1, n2, containment) >= confidence:
        m -= 1
    while m < n2 and _binomial_cdf(m, n2, containment) < confidence:
        m += 1
    return min(m + 1, n2)


def rank_confidence(calibration_count: int, rank: int, containment: float) -> float:
    """P(Binomial(n2, p) <= k - 1): the confidence that the region of rank k holds at least p.

    0 for k = 0 and at p = 1 (no finite ensemble is sure to hold everything).
    """
    if rank <= 0 or containment >= 1.0:
        return 0.0
    return _binomial_cdf(rank - 1, int(calibration_count), containment)


def _binomial_cdf(k: int, n: int, p: float) -> float:
    """P(Binomial(n, p) <= k): scipy.special.bdtr, the regularised incomplete beta function."""
    from scipy.special import bdtr  # imported here: module docstring

    if k >= n:
        return 1.0
    return float(bdtr(k, n, p))


def claim_warnings(
    members: int,
    calibration: int,
    not_landed: int,
    containment: float,
    confidence: float,
    achieved: float,
) -> tuple[str, ...]:
    """What the footprint cannot claim, in words for a log or an operator.

    Parameters
    ----------
    members, calibration, not_landed : int
        Rows given, calibration rows, rows that did not land.
    containment, confidence : float
        The (p, c) asked for.
    achieved : float
        The confidence the footprint achieved.

    Returns
    -------
    tuple of str
        Empty when the claim holds.
    """
    if containment >= 1.0:
        return (
            "containment 1 holds every landed member, but no finite ensemble gives it any "
            "confidence (confidence_achieved 0)",
        )
    if achieved >= confidence:
        return ()
    needed = calibration_members_needed(containment, confidence)
    missing = f", {not_landed} of the {members} not landed (never contained)" if not_landed else ""
    return (
        f"ensemble of {members} members ({calibration} calibrating{missing}) can claim "
        f"({containment:g}, {confidence:g}) only with confidence {achieved:.3g}; "
        f"it takes {2 * needed} landed members ({needed} calibrating)",
    )
