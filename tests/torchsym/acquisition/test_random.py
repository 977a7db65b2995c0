"""RandomScore: seeded, uniform, one generator or one per batch member."""

import pytest
import torch
from torch.testing import assert_close

from torchsym.acquisition import RandomScore, random_score
from torchsym.errors import InputDataError
from torchsym.testing import index_inputs, random_indexed_gaussian

F64 = torch.float64


def test_random_scores_are_seeded_and_uniform():
    X = torch.zeros(500, 3, dtype=F64)
    a = RandomScore(None, torch.Generator().manual_seed(7))(X)
    b = RandomScore(None, torch.Generator().manual_seed(7))(X)
    c = random_score(X, torch.Generator().manual_seed(8))
    assert_close(a, b)
    assert not torch.equal(a, c)
    assert a.shape == (500,) and a.dtype == F64
    assert a.min() >= 0 and a.max() < 1 and abs(a.mean().item() - 0.5) < 0.05
    model = random_indexed_gaussian(10, batch_shape=(4,))
    assert RandomScore(model)(index_inputs(0, 6)).shape == (4, 6)


@pytest.mark.parametrize("batch", [(), (3,), (2, 3)])
def test_random_scores_follow_the_models_batch_shape(batch):
    model = random_indexed_gaussian(10, batch_shape=batch)
    assert RandomScore(model)(index_inputs(0, 6)).shape == (*batch, 6)


def test_one_generator_per_batch_member_draws_as_separate_unbatched_scores():
    """Row r of a batched RandomScore with R generators is what RandomScore(generator=g_r)
    draws on N x d: the batched learner makes the choices of R separate learners."""
    R, N = 4, 25
    X = torch.rand(R, N, 3, generator=torch.Generator().manual_seed(0), dtype=F64)
    gens = [torch.Generator().manual_seed(100 + r) for r in range(R)]
    batched = RandomScore(None, gens)(X)
    for r in range(R):
        one = RandomScore(None, torch.Generator().manual_seed(100 + r))(X[r])
        assert_close(batched[r], one, atol=0, rtol=0)
    # the generators moved on by exactly one draw each: the next call continues the streams
    again = RandomScore(None, gens)(X)
    for r in range(R):
        g = torch.Generator().manual_seed(100 + r)
        RandomScore(None, g)(X[r])
        assert_close(again[r], RandomScore(None, g)(X[r]), atol=0, rtol=0)


def test_one_generator_per_member_of_a_batched_models_shared_inputs():
    model = random_indexed_gaussian(10, batch_shape=(3,))
    X = index_inputs(0, 7)  # N x d, shared by the 3 members
    gens = [torch.Generator().manual_seed(r) for r in range(3)]
    s = RandomScore(model, gens)(X)
    assert s.shape == (3, 7)
    for r in range(3):
        assert_close(s[r], random_score(X, torch.Generator().manual_seed(r)), atol=0, rtol=0)


def test_one_generator_per_leading_member_with_two_batch_dims():
    X = torch.zeros(2, 3, 5, 1)
    gens = [torch.Generator().manual_seed(r) for r in range(2)]
    s = random_score(X, gens)
    assert s.shape == (2, 3, 5)
    for r in range(2):
        assert_close(s[r], random_score(X[r], torch.Generator().manual_seed(r)), atol=0, rtol=0)


def test_a_single_generator_keeps_todays_numbers():
    """Pinned: with one generator the draw is torch.rand(batch x N, generator) as before."""
    X = torch.zeros(2, 5, 3, dtype=F64)
    g = torch.Generator().manual_seed(7)
    want = torch.rand((2, 5), generator=torch.Generator().manual_seed(7), dtype=F64)
    assert_close(RandomScore(None, g)(X), want, atol=0, rtol=0)


def test_generators_that_do_not_match_the_batch_raise():
    gens = [torch.Generator().manual_seed(r) for r in range(3)]
    with pytest.raises(
        InputDataError, match=r"3 generators need X of shape \(3 x \.\.\. x N x d\)"
    ):
        random_score(torch.zeros(2, 5, 1), gens)
    with pytest.raises(InputDataError, match="3 generators"):
        RandomScore(None, gens)(torch.zeros(5, 1))
    with pytest.raises(InputDataError, match="empty pool"):
        RandomScore(None, gens)(torch.zeros(3, 0, 1))
