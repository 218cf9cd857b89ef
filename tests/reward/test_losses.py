"""Plackett-Luce, Bradley-Terry and rank breaking: values, invariants, numerics, maximum likelihood."""

import itertools
import math

import choix
import numpy as np
import pytest
import torch

from rankrl.reward.losses import (
    bradley_terry_nll,
    plackett_luce_log_prob,
    plackett_luce_nll,
    rank_break,
)


def _random_rankings(batch: int, k: int, generator: torch.Generator) -> torch.Tensor:
    return torch.stack([torch.randperm(k, generator=generator) for _ in range(batch)])


def test_pl_with_two_items_equals_bradley_terry():
    g = torch.Generator().manual_seed(1)
    scores = torch.randn(64, 2, generator=g, dtype=torch.float64) * 3
    ranking = _random_rankings(64, 2, g)
    label = (ranking[:, 0] == 0).double()  # item 0 ranked first <=> a preferred
    pl = plackett_luce_nll(scores, ranking, reduction="none")
    bt = bradley_terry_nll(scores[:, 0], scores[:, 1], label, reduction="none")
    torch.testing.assert_close(pl, bt, rtol=0, atol=1e-12)
    torch.testing.assert_close(plackett_luce_nll(scores, ranking), bt.mean(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", [2, 3, 4, 5])
@pytest.mark.parametrize("scale", [1.0, 30.0])
def test_pl_probabilities_over_all_orderings_sum_to_one(k, scale):
    g = torch.Generator().manual_seed(k)
    scores = torch.randn(3, k, generator=g, dtype=torch.float64) * scale
    perms = torch.tensor(list(itertools.permutations(range(k))))  # [K!, K]
    log_p = plackett_luce_log_prob(scores.repeat_interleave(len(perms), 0), perms.repeat(3, 1)).view(3, -1)
    assert len(perms) == math.factorial(k)
    torch.testing.assert_close(log_p.exp().sum(dim=1), torch.ones(3, dtype=torch.float64), rtol=0, atol=1e-12)


def test_pl_matches_the_product_formula():
    scores = torch.tensor([[0.3, -1.2, 2.0, 0.5]], dtype=torch.float64)
    ranking = torch.tensor([[2, 3, 0, 1]])
    s = scores[0, ranking[0]].tolist()
    expected = 0.0
    for k in range(len(s)):
        expected -= s[k] - math.log(sum(math.exp(v) for v in s[k:]))
    assert plackett_luce_nll(scores, ranking).item() == pytest.approx(expected, abs=1e-12)


def test_gradients_pass_gradcheck():
    g = torch.Generator().manual_seed(2)
    scores = torch.randn(5, 4, generator=g, dtype=torch.float64, requires_grad=True)
    ranking = _random_rankings(5, 4, g)
    assert torch.autograd.gradcheck(lambda s: plackett_luce_nll(s, ranking), (scores,))
    a = torch.randn(6, generator=g, dtype=torch.float64, requires_grad=True)
    b = torch.randn(6, generator=g, dtype=torch.float64, requires_grad=True)
    label = torch.tensor([1.0, 0.0, 0.5, 1.0, 0.0, 0.5], dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda x, y: bradley_terry_nll(x, y, label), (a, b))


def test_adding_a_constant_per_query_changes_nothing():
    g = torch.Generator().manual_seed(3)
    scores = torch.randn(8, 5, generator=g, dtype=torch.float64, requires_grad=True)
    shifted = (scores.detach() + torch.randn(8, 1, generator=g, dtype=torch.float64) * 100).requires_grad_()
    ranking = _random_rankings(8, 5, g)
    nll, nll_shifted = plackett_luce_nll(scores, ranking), plackett_luce_nll(shifted, ranking)
    torch.testing.assert_close(nll, nll_shifted, rtol=1e-12, atol=1e-10)
    nll.backward()
    nll_shifted.backward()
    torch.testing.assert_close(scores.grad, shifted.grad, rtol=1e-9, atol=1e-9)
    # gradients of a shift-invariant loss sum to zero within each query
    torch.testing.assert_close(scores.grad.sum(dim=1), torch.zeros(8, dtype=torch.float64), rtol=0, atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_extreme_scores_give_finite_values_and_gradients(dtype):
    scores = torch.tensor([[1e4, -1e4, 0.0, 5e3], [-1e4, 1e4, -1e4, 1e4]], dtype=dtype, requires_grad=True)
    ranking = torch.tensor([[1, 0, 2, 3], [3, 1, 0, 2]])
    nll = plackett_luce_nll(scores, ranking, reduction="none")
    nll.sum().backward()
    assert torch.isfinite(nll).all() and torch.isfinite(scores.grad).all()
    # row 0, ranked scores (-1e4, 1e4, 0, 5e3): terms 1e4 - (-1e4), 1e4 - 1e4, 5e3 - 0
    assert nll[0].item() == pytest.approx(2.5e4, rel=1e-6)
    # row 1, ranked scores (1e4, 1e4, -1e4, -1e4): terms log 2, 0, log 2
    assert nll[1].item() == pytest.approx(2 * math.log(2), abs=1e-3)
    a = torch.tensor([1e4, -1e4], dtype=dtype, requires_grad=True)
    bt = bradley_terry_nll(a, -a, torch.tensor([0.0, 1.0], dtype=dtype), reduction="none")
    bt.sum().backward()
    assert torch.isfinite(bt).all() and torch.isfinite(a.grad).all()
    assert bt[0].item() == pytest.approx(2e4, rel=1e-6)


def test_bt_labels_are_symmetric_and_a_tie_is_the_average():
    g = torch.Generator().manual_seed(4)
    a, b = torch.randn(10, generator=g, dtype=torch.float64), torch.randn(10, generator=g, dtype=torch.float64)
    ones = torch.ones(10, dtype=torch.float64)
    prefer_a = bradley_terry_nll(a, b, ones, reduction="none")
    prefer_b = bradley_terry_nll(a, b, 0 * ones, reduction="none")
    torch.testing.assert_close(prefer_b, bradley_terry_nll(b, a, ones, reduction="none"))
    torch.testing.assert_close(bradley_terry_nll(a, b, 0.5 * ones, reduction="none"), (prefer_a + prefer_b) / 2)
    # a tie pulls the two scores together: zero gradient only when they are equal
    s = torch.tensor([0.7, 0.7], dtype=torch.float64, requires_grad=True)
    bradley_terry_nll(s[:1], s[1:], 0.5).backward()
    torch.testing.assert_close(s.grad, torch.zeros(2, dtype=torch.float64))


@pytest.mark.parametrize("k,pairs", [(2, 1), (3, 3), (4, 6), (5, 10)])
def test_rank_break_gives_every_implied_pair_once(k, pairs):
    g = torch.Generator().manual_seed(k)
    ranking = _random_rankings(7, k, g)
    winner, loser = rank_break(ranking)
    assert winner.shape == loser.shape == (7, pairs)
    position = torch.argsort(ranking, dim=1)  # rank position of each item
    assert (position.gather(1, winner) < position.gather(1, loser)).all()
    for row_w, row_l in zip(winner.tolist(), loser.tolist()):
        assert {frozenset(p) for p in zip(row_w, row_l)} == {frozenset(p) for p in itertools.combinations(range(k), 2)}


def test_rank_break_of_two_items_is_the_pair_itself():
    scores = torch.randn(9, 2, dtype=torch.float64)
    ranking = torch.tensor([[0, 1], [1, 0], [0, 1]] * 3)
    winner, loser = rank_break(ranking)
    broken = bradley_terry_nll(scores.gather(1, winner)[:, 0], scores.gather(1, loser)[:, 0], 1.0)
    torch.testing.assert_close(broken, plackett_luce_nll(scores, ranking))


def test_bad_shapes_are_rejected():
    with pytest.raises(ValueError, match="K >= 2"):
        plackett_luce_nll(torch.zeros(3, 1), torch.zeros(3, 1, dtype=torch.long))
    with pytest.raises(ValueError, match="same shape"):
        plackett_luce_nll(torch.zeros(3, 4), torch.zeros(3, 3, dtype=torch.long))
    with pytest.raises(ValueError, match="long"):
        plackett_luce_nll(torch.zeros(3, 2), torch.zeros(3, 2))
    with pytest.raises(ValueError, match="reduction"):
        plackett_luce_nll(torch.zeros(1, 2), torch.tensor([[0, 1]]), reduction="max")
    with pytest.raises(ValueError, match="differ in shape"):
        bradley_terry_nll(torch.zeros(3), torch.zeros(4), 1.0)
    with pytest.raises(ValueError, match="K >= 2"):
        rank_break(torch.zeros(3, 1, dtype=torch.long))


def _sample_pl_rankings(theta: np.ndarray, n: int, k: int, rng: np.random.Generator):
    """Queries of k random items (shown in random order) ranked by Plackett-Luce(theta), via Gumbel-max."""
    shown = np.stack([rng.choice(len(theta), size=k, replace=False) for _ in range(n)])
    noisy = theta[shown] + rng.gumbel(size=shown.shape)
    order = np.argsort(-noisy, axis=1)  # positions into `shown`, best -> worst
    return shown, order


def _fit_free_scores(shown: np.ndarray, order: np.ndarray, n_items: int) -> np.ndarray:
    theta = torch.zeros(n_items, dtype=torch.float64, requires_grad=True)
    items, ranking = torch.as_tensor(shown), torch.as_tensor(order)
    opt = torch.optim.LBFGS([theta], max_iter=500, tolerance_grad=1e-12, tolerance_change=1e-14,
                            line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = plackett_luce_nll(theta[items], ranking)
        loss.backward()
        return loss

    opt.step(closure)
    est = theta.detach().numpy()
    return est - est.mean()


def test_maximum_likelihood_recovers_generating_scores_and_agrees_with_choix():
    rng = np.random.default_rng(0)
    truth = np.array([1.5, 1.0, 0.6, 0.2, 0.0, -0.4, -0.9, -2.1])
    truth = truth - truth.mean()
    shown, order = _sample_pl_rankings(truth, n=4000, k=4, rng=rng)
    est = _fit_free_scores(shown, order, len(truth))

    # up to a shift: both are centred; 4000 rankings of 4 give standard errors of about 0.04
    assert np.abs(est - truth).max() < 0.15
    assert np.argsort(est).tolist() == np.argsort(truth).tolist()

    ranked_items = [row[o].tolist() for row, o in zip(shown, order)]  # choix: items best first
    # choix's iterative Luce spectral ranking converges to the (unregularised) ML estimate
    reference = choix.ilsr_rankings(len(truth), ranked_items, alpha=0.0, tol=1e-10)
    np.testing.assert_allclose(est, reference - reference.mean(), atol=1e-5)


# --------------------------------------------------------------------------- weak orders


def test_strict_tiers_give_the_strict_likelihood():
    torch.manual_seed(1)
    scores = torch.randn(6, 5, dtype=torch.float64)
    ranking = torch.stack([torch.randperm(5) for _ in range(6)])
    strict = torch.arange(5).expand(6, 5)
    assert torch.allclose(plackett_luce_nll(scores, ranking, "none", tiers=strict), plackett_luce_nll(scores, ranking, "none"))


def test_tied_pl_is_breslow_by_hand():
    s = torch.tensor([[1.0, -0.5, 2.0, 0.3]], dtype=torch.float64)
    ranking = torch.tensor([[2, 0, 1, 3]])  # item 2 best, then {0, 1} tied, then 3
    tiers = torch.tensor([[0, 1, 1, 2]])
    lse = lambda *v: math.log(sum(math.exp(x) for x in v))
    a, b, c, d = s[0].tolist()
    expected = (lse(a, b, c, d) - c) + (lse(a, b, d) - a) + (lse(a, b, d) - b) + 0.0
    assert plackett_luce_nll(s, ranking, tiers=tiers).item() == pytest.approx(expected, rel=1e-12)


def test_tied_pl_does_not_prefer_either_tied_item():
    s = torch.zeros(1, 3, dtype=torch.float64, requires_grad=True)
    plackett_luce_nll(s, torch.tensor([[0, 1, 2]]), tiers=torch.tensor([[0, 0, 1]])).backward()
    assert s.grad[0, 0] == pytest.approx(s.grad[0, 1].item())  # both tied items pushed up alike
    assert s.grad[0, 0] < 0 < s.grad[0, 2]


def test_strict_pairs_drop_pairs_within_a_tier():
    from rankrl.reward.losses import strict_pairs

    tiers = torch.tensor([[0, 0, 1, 2]])
    winner, loser = rank_break(torch.tensor([[3, 1, 0, 2]]))
    keep = strict_pairs(tiers)
    assert keep.tolist() == [[False, True, True, True, True, True]]
    assert (winner[keep].tolist(), loser[keep].tolist()) == ([3, 3, 1, 1, 0], [0, 2, 0, 2, 2])
